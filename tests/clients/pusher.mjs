// A client of pmet's evaluation server that is not pmet's own: plain gym-http-api over HTTP,
// with Node's built-in fetch. It plays every trial the server hands out with a fixed pattern
// of pushes (round the outline, 5 mm each), as a participant in another language would.
//   node pusher.mjs URL TOKEN
const [url, token] = process.argv.slice(2);
const headers = { "Content-Type": "application/json", Authorization: `Bearer ${token}` };

async function call(method, path, body) {
  const r = await fetch(url + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const text = await r.text();
  return { status: r.status, body: text ? JSON.parse(text) : null };
}

let played = 0;
for (;;) {
  const c = await call("POST", "/v1/envs/", { env_id: "PMETPush-v0" });
  if (c.status === 403) break; // every trial handed out
  if (c.status !== 200) throw new Error(`create: ${c.status} ${JSON.stringify(c.body)}`);
  const id = c.body.instance_id;
  for (let i = 0; i < c.body.iterations; i++) {
    const r = await call("POST", `/v1/envs/${id}/reset/`);
    if (r.status !== 200) throw new Error(`reset: ${r.status} ${JSON.stringify(r.body)}`);
    for (let k = 0, done = false; !done; k++) {
      const s = await call("POST", `/v1/envs/${id}/step/`, { action: [((k * 0.37) % 2) - 1, -0.7] });
      if (s.status !== 200) throw new Error(`step: ${s.status} ${JSON.stringify(s.body)}`);
      done = s.body.done;
    }
  }
  await call("POST", `/v1/envs/${id}/close/`);
  played++;
  if (c.body.trial === c.body.trials) break; // the last trial: the server stops once it is closed
}
console.log(`played ${played} trials`);

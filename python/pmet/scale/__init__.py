"""pmet at scale: evaluation trials as Ray tasks (:mod:`~pmet.scale.ray`, the ``ray`` backend),
RLlib's env creator (:mod:`~pmet.scale.rllib`) and Minari datasets of agents' episodes
(:mod:`~pmet.scale.minari`). Each needs its extra (``ray``, ``minari``), imported where used."""

//! Contact generation between the finger's ball and the object's outline.
//!
//! rapier's default dispatcher treats the closed-polyline outline as a composite shape: every
//! segment whose box the ball's box overlaps gets its own manifold, and every segment within
//! `physics.contact_prediction` of the ball gets a speculative contact (several per step of a
//! push, for one physical contact). Each manifold costs the island solver as much as a real
//! contact, and the one that carries the load changes (and loses its warm start) whenever the
//! closest point crosses a vertex.
//!
//! [`BallOnOutline`] makes one manifold per ball–outline pair instead, with one contact at the
//! exact closest point of the outline (parry's polyline projection, through its segment
//! tree), the way parry treats a ball against any convex shape. That is the contact of a disc
//! on a curve: one point, normal along the shortest distance, as long as the ball is not in a
//! concave pocket of radius under its own, nor in a gap narrower than it (where it would rest
//! on two points). `World::new` uses it only where the outline has neither for the ball grown
//! by the prediction distance ([`crate::geometry::Polygon::touched_once_by_disc`]) and the
//! scenario asks for it (`physics.finger_contact`, default `single`). Every other pair goes to
//! parry's [`DefaultQueryDispatcher`].
//!
//! A push costs markedly less than with parry's contacts (docs/performance.md#a-push); both
//! contacts agree with the quasi-static reference of `tests/test_oracle.py`, and with each
//! other within the bounds `env/tests/physics.rs` asserts (docs/physics-validation.md).

use rapier2d::geometry::{ContactData, ContactManifold, ContactManifoldData};
use rapier2d::math::{Pose, Real, Vector};
use rapier2d::parry::query::details::{
    contact_manifold_convex_ball_shapes, ContactManifoldsWorkspace, NormalConstraints,
};
use rapier2d::parry::query::{
    ClosestPoints, Contact, DefaultQueryDispatcher, NonlinearRigidMotion,
    PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit, ShapeCastOptions, ShapeDistance,
    ShapeIntersection, Unsupported,
};
use rapier2d::parry::shape::{Shape, ShapeType};

/// The narrow-phase dispatcher: one contact between a ball and a polyline, parry's default for
/// everything else.
#[derive(Debug, Clone, Copy, Default)]
pub struct BallOnOutline;

/// Is this the ball–polyline pair?
fn ball_and_polyline(g1: &dyn Shape, g2: &dyn Shape) -> bool {
    matches!(
        (g1.shape_type(), g2.shape_type()),
        (ShapeType::Ball, ShapeType::Polyline) | (ShapeType::Polyline, ShapeType::Ball)
    )
}

impl QueryDispatcher for BallOnOutline {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        local_vel12: Vector,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: Real,
        end_time: Real,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

impl PersistentQueryDispatcher<ContactManifoldData, ContactData> for BallOnOutline {
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        if !ball_and_polyline(g1, g2) {
            return DefaultQueryDispatcher
                .contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace);
        }
        manifolds.truncate(1);
        if manifolds.is_empty() {
            manifolds.push(ContactManifold::new());
        }
        // the polyline's projection is exact (its closest segment, through its tree), so the
        // convex–ball generator gives the contact of a ball on the curve
        contact_manifold_convex_ball_shapes(
            pos12,
            g1,
            g2,
            None,
            None,
            prediction,
            &mut manifolds[0],
        );
        Ok(())
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        normal_constraints1: Option<&dyn NormalConstraints>,
        normal_constraints2: Option<&dyn NormalConstraints>,
        prediction: Real,
        manifold: &mut ContactManifold,
    ) -> Result<(), Unsupported> {
        DefaultQueryDispatcher.contact_manifold_convex_convex(
            pos12,
            g1,
            g2,
            normal_constraints1,
            normal_constraints2,
            prediction,
            manifold,
        )
    }
}

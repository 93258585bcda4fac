"""Turning wheels in Meshcat for a differential-drive base.

The model is the paper's unicycle: the wheels are not bodies of the plant (they
would add joints to q), so their angles are integrated here from the wheel rates
ω_L,R = (v ∓ φ̇ b/2)/r and drawn as a spoke on each wheel, live and in the
recording that becomes replay.html.
"""

import numpy as np
from pydrake.geometry import Box, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from drake_mm.constraints import DifferentialDrive
from drake_mm.model import ModelTerms
from drake_mm.plant_cache import declare_plant_context_cache

PATH = "drake_mm/wheels"


class WheelVisualizer(LeafSystem):
    """Input `estimated_state` (q, η). Discrete state: the two wheel angles (rad),
    integrated at the publish rate; a visualization, not part of the dynamics."""

    def __init__(self, plant, terms: ModelTerms, meshcat, wheel_radius: float, axle_track: float,
                 period: float = 1 / 64):
        super().__init__()
        self._meshcat, self._r, self._b, self._period = meshcat, wheel_radius, axle_track, period
        self._n = terms.n
        self._heading_frame = terms.handles.base_body.body_frame()
        self._state = self.DeclareVectorInputPort(
            name="estimated_state", size=terms.n + terms.constraint.num_actuators)
        self._plant_context = declare_plant_context_cache(
            self, plant, [self.input_port_ticket(self._state.get_index())],
            lambda ctx, pc: plant.SetPositions(pc, self._state.Eval(ctx)[:self._n]))
        self._angles = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._integrate)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._draw)
        self._hubs, width = self._wheel_hubs(terms.description, axle_track, wheel_radius)
        for side in ("left", "right"):
            # A spoke through each wheel, a little wider than it, so its rotation shows on both faces.
            meshcat.SetObject(f"{PATH}/{side}", Box(0.012, width + 0.004, 1.9 * wheel_radius),
                              Rgba(0.95, 0.95, 0.95, 1))

    @staticmethod
    def _wheel_hubs(description, axle_track, wheel_radius):
        """Hub positions in the heading frame {3} (left, right) and the wheel width: those of the
        description's wheel cylinders when it draws some, else on the axle at ±b/2 on the floor."""
        link = description.link_for(description.base.joints[2])
        cylinders = [v for v in (link.visuals if link else []) if v.shape == "cylinder" and abs(v.position[1]) > 0]
        if len(cylinders) >= 2:
            left = max(cylinders, key=lambda v: v.position[1])
            right = min(cylinders, key=lambda v: v.position[1])
            return (np.array(left.position), np.array(right.position)), max(left.size[1], right.size[1])
        return (np.array([0.0, axle_track / 2, np.nan]), np.array([0.0, -axle_track / 2, np.nan])), 0.04

    def wheel_angles(self, context) -> np.ndarray:
        return context.get_discrete_state(self._angles).get_value().copy()

    def _integrate(self, context, discrete_state):
        eta = self._state.Eval(context)[self._n:]
        rates = np.array(DifferentialDrive.wheel_speeds(eta, self._r, self._b))
        discrete_state.set_value(self._angles, self.wheel_angles(context) + self._period * rates)

    def _draw(self, context):
        X_W3 = self._heading_frame.CalcPoseInWorld(self._plant_context.Eval(context))
        angles = self.wheel_angles(context)
        for side, hub, angle in (("left", self._hubs[0], angles[0]), ("right", self._hubs[1], angles[1])):
            center = X_W3.translation() + X_W3.rotation().matrix() @ np.nan_to_num(hub)
            if np.isnan(hub[2]):
                center[2] = self._r   # no drawn wheel: the axle at wheel-radius height above the floor
            # The wheel turns about the base's lateral axis y3.
            X = RigidTransform(X_W3.rotation() @ RotationMatrix.MakeYRotation(angle), center)
            # With a time, Meshcat also records the pose while a recording is running (replay.html).
            self._meshcat.SetTransform(f"{PATH}/{side}", X, context.get_time())

"""What a sampled controller sees: the state (q, η) with seeded Gaussian noise, K whole periods late.

    reduced_state ──► SampledSensor ──measured_state──► controller ──► ZeroOrderHold

The measurement of tick k (at t_k = k h) is x(t_k) + σ ⊙ n_k, with n_k standard normal and a function of
(seed, k) alone: the same seed gives the same noise in every run, context and simulator, whatever was
evaluated before (a Generator kept in the system would hand out its numbers in evaluation order instead).
The controller at tick k sees measurement k − K; before the first K ticks, the initial state without
noise (the robot stood there before the run). The plant's own state is never touched.

Direct feedthrough without a delay, so that the controller's hold latches the measurement of the same
tick: with the measurement in discrete state the hold, updated at the same instant from the same
pre-update context, would read the previous tick's (one period of delay that nobody asked for). With a
delay, the last K measurements are the discrete state (a ring of K rows, oldest first), updated once per
period.
"""

import numpy as np
from pydrake.systems.framework import BasicVector

from drake_mm.systems.leaf_system import LeafSystemWithoutContinuousState, input_vector

# Noise is drawn in blocks of this many ticks: a Generator costs ~60 µs to make, one per tick would be
# most of a QP tick; a block of normals costs about as much as the Generator.
NOISE_BLOCK_TICKS = 1024


class GaussianTicks:
    """n_k, standard normal of size `size` per tick k ≥ 0, reproducible from (seed, k).

    Block b = k // NOISE_BLOCK_TICKS comes from numpy's Generator seeded with (seed, b); the last block
    is kept (a memo of a pure function: any context may read it)."""

    def __init__(self, seed: int, size: int):
        self._seed, self._size = int(seed), int(size)
        self._block_index, self._block = None, None

    def __call__(self, tick: int) -> np.ndarray:
        block, row = divmod(int(tick), NOISE_BLOCK_TICKS)
        if block != self._block_index:
            rng = np.random.default_rng([self._seed, block])
            self._block, self._block_index = rng.standard_normal((NOISE_BLOCK_TICKS, self._size)), block
        return self._block[row]


class SampledSensor(LeafSystemWithoutContinuousState):
    """Input `reduced_state` (q, η); output `measured_state`: what the controller sees at each tick.

    Args:
        period: the controller's period h (s); ticks are at t = k h.
        deviation: σ per component of (q, η) (m, rad, m/s, rad/s); zeros for no noise.
        seed: of the noise.
        delay_periods: K ≥ 0, the measurement's age in periods.
        initial_state: what the controller sees in the first K ticks (the initial (q, η)).
    """

    def __init__(self, period: float, deviation, seed: int, delay_periods: int, initial_state):
        super().__init__()
        deviation = np.asarray(deviation, float).reshape(-1)
        size = deviation.size
        initial_state = np.asarray(initial_state, float).reshape(-1)
        if initial_state.size != size:
            raise ValueError(f"initial_state: expected {size} numbers (one per deviation), got {initial_state.size}")
        if not (np.all(np.isfinite(deviation)) and np.all(deviation >= 0)):
            raise ValueError("deviation: expected finite, non-negative standard deviations")
        if int(delay_periods) != delay_periods or delay_periods < 0:
            raise ValueError(f"delay_periods: is {delay_periods}; expected a whole number ≥ 0")
        self._period, self._deviation, self._delay = float(period), deviation, int(delay_periods)
        self._noisy = bool(np.any(deviation > 0))
        self._noise = GaussianTicks(seed, size)
        self._state = self.DeclareVectorInputPort(name="reduced_state", size=size)
        if self._delay == 0:
            self.DeclareVectorOutputPort("measured_state", size, self._calc_now,
                                         prerequisites_of_calc={self.time_ticket(), self._state.ticket()})
            return
        self._ring = self.DeclareDiscreteState(BasicVector(np.tile(initial_state, self._delay)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._push)
        self.DeclareVectorOutputPort("measured_state", size, self._calc_oldest,
                                     prerequisites_of_calc={self.discrete_state_ticket(self._ring)})

    @property
    def delay_periods(self) -> int:
        return self._delay

    def tick(self, time: float) -> int:
        """k of the tick at `time` (the ticks are at multiples of the period)."""
        return int(round(time / self._period))

    def measurement(self, context) -> np.ndarray:
        """The measurement of the tick at the context's time: x + σ ⊙ n_k (x itself without noise)."""
        x = np.array(input_vector(self._state, context))
        if self._noisy:
            x += self._deviation * self._noise(self.tick(context.get_time()))
        return x

    def _calc_now(self, context, output):
        output.SetFromVector(self.measurement(context))

    def _calc_oldest(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._ring).value()[:self._deviation.size])

    def _push(self, context, discrete_state):
        size = self._deviation.size
        ring = context.get_discrete_state(self._ring).value()
        discrete_state.get_mutable_vector(self._ring).SetFromVector(
            np.concatenate([ring[size:], self.measurement(context)]))

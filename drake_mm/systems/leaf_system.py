"""A LeafSystem base for Python systems without continuous state.

A Diagram's derivative evaluation calls CalcTimeDerivatives on every subsystem,
stateless ones included. For a Python LeafSystem the call goes through
pydrake's trampoline, which looks for a Python override of
`DoCalcTimeDerivatives`; when there is none the failed lookup costs about 3 µs
(it goes through a Python exception), every evaluation, per system. Defining
the no-op override here makes the lookup succeed and the call ~0.3 µs.
"""

from pydrake.systems.framework import LeafSystem


class LeafSystemWithoutContinuousState(LeafSystem):
    """LeafSystem with a no-op `DoCalcTimeDerivatives`, for systems with no continuous state.

    Declaring continuous state raises: such a system needs its own derivatives.
    """

    def DoCalcTimeDerivatives(self, context, derivatives):
        # Deliberately empty: there is no continuous state (see the module docstring for why
        # this override exists at all).
        pass

    def DeclareContinuousState(self, *args, **kwargs):
        raise TypeError(f"{type(self).__name__} derives from LeafSystemWithoutContinuousState, whose "
                        "DoCalcTimeDerivatives does nothing; derive from LeafSystem to declare continuous state")


def input_vector(port, context):
    """A vector input's value as a read-only view of Drake's cached value, without the copy that
    `port.Eval` makes (~0.5 µs). Valid during the calling calc only: use it, don't keep it."""
    return port.EvalBasicVector(context).get_value()

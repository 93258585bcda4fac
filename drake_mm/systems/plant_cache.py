"""A plant context kept in a LeafSystem's cache, refreshed only when its inputs change.

Drake's own controllers (inverse_dynamics.cc) do this instead of holding a
mutable context member: a member would break thread safety and caching.
"""

from pydrake.common.value import Value
from pydrake.systems.framework import ValueProducer


def declare_plant_context_cache(system, plant, prerequisite_tickets, set_plant_state):
    """Declares a cache entry holding a plant context.

    Args:
        prerequisite_tickets: the tickets (input ports, state) it depends on.
        set_plant_state: f(system_context, plant_context) writing q and v.

    Returns:
        The CacheEntry; `entry.Eval(context)` gives the up-to-date plant context.
    """
    model_value = Value(plant.CreateDefaultContext())

    def calc(context, abstract_value):
        set_plant_state(context, abstract_value.get_mutable_value())

    return system.DeclareCacheEntry(
        description="plant_context",
        value_producer=ValueProducer(allocate=model_value.Clone, calc=calc),
        prerequisites_of_calc=set(prerequisite_tickets))

"""Model mismatch: the plant simulates a different robot than the controller believes in.

The controller keeps the nominal description; the simulated plant gets a
perturbed one: an explicit description (`robot`), and/or relative changes of
the nominal (or explicit) one:

    mass_scale             per link (description.links order), or one value for all: the mass
                           and, the shape kept, the rotational inertia scale by it
    inertia_scale          per link or one value: the rotational inertia (about the COM) only
    center_of_mass_offset  per link [dx, dy, dz] in metres (or one triple for all), in the
                           link's DH frame
    length_scale           per DH row or one value: scales a and d of the row (visuals and
                           centres of mass are left as they are)

`perturbed_description` is pure: the nominal description is never mutated. The fields are the
scenario's data (drake_mm/scenario/mismatch_config.py: ModelMismatch); this module applies them.
"""

import copy
import dataclasses

from pydrake.multibody.tree import UnitInertia


def per_item(values, count: int):
    """One value per item: the list itself, or its single value repeated (None: None)."""
    if values is None:
        return None
    values = list(values)
    return values * count if len(values) == 1 else values


def _box_inertia(link) -> list[float]:
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] of a link given as a uniform solid box (SI)."""
    I = (UnitInertia.SolidBox(*link.box) * link.mass).CopyToFullMatrix3()
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def perturbed_description(nominal, mismatch, load=None):
    """The description the simulated plant gets (a new object; `nominal` is untouched).

    Args:
        nominal: the controller's RobotDescription (SI, as load_description returns it).
        mismatch: a ModelMismatch, or None (then a deep copy of nominal).
        load: loads `mismatch.robot` (default description_cache.cached_description).
    """
    if mismatch is not None and mismatch.robot is not None:
        if load is None:
            from drake_mm.model.description_cache import cached_description as load
        base = load(mismatch.robot)
    else:
        base = nominal
    d = copy.deepcopy(base)
    if mismatch is None:
        return d
    n_links = len(d.links)
    mass = per_item(mismatch.mass_scale, n_links)
    inertia = per_item(mismatch.inertia_scale, n_links)
    com = per_item(mismatch.center_of_mass_offset, n_links)
    links = []
    for i, link in enumerate(d.links):
        ms = 1.0 if mass is None else float(mass[i])
        js = 1.0 if inertia is None else float(inertia[i])
        changes = {}
        if ms != 1.0:
            changes["mass"] = link.mass * ms
        if js != 1.0:
            # An explicit inertia: the box's (at the scaled mass), scaled. Drake's box
            # inertia is mass x unit inertia, so a box link with only mass_scale stays a box.
            box_or_explicit = _box_inertia(dataclasses.replace(link, mass=link.mass * ms)) if link.box is not None \
                else [x * ms for x in link.inertia]
            changes.update(box=None, inertia=[x * js for x in box_or_explicit])
        elif ms != 1.0 and link.inertia is not None:
            changes["inertia"] = [x * ms for x in link.inertia]
        if com is not None:
            changes["center_of_mass"] = [float(c) + float(o) for c, o in zip(link.center_of_mass, com[i])]
        links.append(dataclasses.replace(link, **changes) if changes else link)
    lengths = per_item(mismatch.length_scale, len(d.joints))
    joints = d.joints if lengths is None else [
        dataclasses.replace(j, a=j.a * float(s), d=j.d * float(s)) for j, s in zip(d.joints, lengths)]
    source = f"{d.source or d.name} (perturbed: {', '.join(mismatch.perturbed_fields())})"
    return dataclasses.replace(d, links=links, joints=joints, source=source)


def describe(mismatch) -> dict:
    """The summary's view: {"model_mismatch": bool, "model_mismatch_fields": "mass_scale,..."}."""
    active = mismatch is not None and mismatch.active
    return {"model_mismatch": bool(active),
            "model_mismatch_fields": ",".join(mismatch.perturbed_fields()) if active else ""}


__all__ = ["perturbed_description", "describe", "per_item"]

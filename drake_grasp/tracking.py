"""Contact tracking for the grasp controller: :class:`ContactTracker` and :class:`ContactSet`.

Every ``k``-th control step the controller re-derives the hand–object contacts from the
geometry: a QueryObject (the controller's ``geometry_query`` input, connected to the
SceneGraph) and :func:`~drake_grasp.contacts.find_contacts`, which asks Drake one
(hand geometry, object geometry) pair at a time (never the all-pairs query, which hangs on
some real hands, see :mod:`drake_grasp.proximity`).

The set changes with hysteresis: a contact of the current set stays while its pair's signed
distance is at most ``drop_distance``; a new pair joins when it is at most ``add_distance``
(< ``drop_distance``), so a contact at the edge does not flicker in and out. A contact is
named by its hand body (``body[k]`` when a body has several), as :func:`find_contacts` names
it; a set with the same names is the same set (its body-fixed points are kept), so the
programs are rebuilt only when a name joins or leaves.

The controller's path (:meth:`ContactTracker.track`) asks the controller's live QueryObject
for each pair's signed distance only and derives the names from those; the full
:class:`~drake_grasp.contacts.Contact` objects (witness points, frames, body-fixed points) are
made only when the set changes. Same pairs, same order, same hysteresis as
:meth:`~ContactTracker.find` + :meth:`~ContactTracker.next_set` (tested), at a fraction of
the cost: on the Shadow hand the signed distances of its 22 hand–object pairs take ~35 µs in
Drake, the Contact objects ~2 ms in Python (``benchmarks/shadow.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from drake_grasp.contacts import contacts_from_query, find_contacts, geometry_layout
from drake_grasp.errors import GraspInputError

__all__ = ["ContactSet", "ContactTracker"]


class ContactSet:
    """An immutable tuple of :class:`~drake_grasp.contacts.Contact` (the controller's abstract state).

    Drake copies abstract state on every unrestricted update; this value is immutable, so a
    copy returns itself (no deep copy of the contacts' arrays per step).
    """

    __slots__ = ("contacts", "key", "names")

    def __init__(self, contacts=()):
        self.contacts = tuple(contacts)
        self.names = tuple(c.name for c in self.contacts)
        self.key = frozenset(self.names)  # the set's identity (names, any order)

    def __len__(self):
        return len(self.contacts)

    def __deepcopy__(self, memo):
        return self

    def __copy__(self):
        return self

    def __repr__(self):
        return f"ContactSet({list(self.names)})"


@dataclass(frozen=True)
class ContactTracker:
    """Finds the hand–object contacts present now and decides the next contact set.

    Args:
        plant: the finalized plant; object_body: the object's body.
        add_distance: a new contact joins at a signed distance <= this [m].
        drop_distance: a contact of the set leaves at a signed distance > this [m].
    """

    plant: MultibodyPlant
    object_body: object
    add_distance: float = 1e-4
    drop_distance: float = 5e-4

    def __post_init__(self):
        for name in ("add_distance", "drop_distance"):
            value = getattr(self, name)
            try:
                ok = float(value) >= 0 and float(value) < float("inf")
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise GraspInputError(f"tracking {name} must be a finite number >= 0 [m]; got {value!r}")
        if self.add_distance > self.drop_distance:
            raise GraspInputError(f"tracking add_distance ({self.add_distance}) must be <= drop_distance "
                                  f"({self.drop_distance}) [m]")

    def _pairs(self):
        """The hand-object geometry pairs in the order :func:`find_contacts` asks them, each with its
        sort key and body; made once (the plant's geometry does not change)."""
        layout = self.__dict__.get("_layout")
        if layout is None:
            hand_ids, object_ids, welded = geometry_layout(self.plant, self.object_body)
            names = {b: self.plant.get_body(BodyIndex(b)).name() for b, _ in hand_ids.values()}
            pairs = tuple((h, o, (0 if b in welded else 1, b, k, rank), b)
                          for h, (b, k) in hand_ids.items() for o, rank in object_ids.items())
            layout = ((hand_ids, object_ids, welded), pairs, names)
            object.__setattr__(self, "_layout", layout)  # a memo of the plant, not tracking state
        return layout

    def track(self, query, plant_context, current: ContactSet) -> ContactSet | None:
        """:meth:`next_set` of :meth:`find`'s contacts, from a QueryObject (e.g. a controller's live
        ``geometry_query`` input) at the positions of ``plant_context`` (a plant context; its geometry
        port is not read). Contacts are made only when the set changes; None when it does not.

        Raises:
            ModelError: as :func:`~drake_grasp.contacts.find_contacts` (a pair within the drop
                distance with no normal); a pair Drake cannot answer warns as there.
        """
        if self.unchanged(query, current):
            return None
        return self._next_from_contacts(query, plant_context, current, self._pairs()[0])

    def unchanged(self, query, current: ContactSet) -> bool:
        """True when :meth:`track` would return None (the set stays), from the signed distances of
        the hand-object pairs alone; False when the set changes or the distances do not decide it
        (a pair Drake rejects in this order, a near pair with no normal): :meth:`track` then
        makes the contacts. Needs no plant context (a caller sets one only when this is False)."""
        _, pairs, body_names = self._pairs()
        drop = float(self.drop_distance)
        distance_of = query.ComputeSignedDistancePairClosestPoints
        near = []
        for h, o, key, b in pairs:
            try:
                d = distance_of(h, o)
            except RuntimeError:
                # a pair Drake rejects in this order: find_contacts' own path (the retry with the
                # geometries swapped, the warning when that fails too)
                return False
            distance = d.distance
            if distance <= drop:
                nhat = d.nhat_BA_W
                if not math.isfinite(nhat[0] + nhat[1] + nhat[2]):  # no normal: its fallback, or its error
                    return False
                near.append((key, b, distance))
        near.sort(key=lambda item: item[0])
        counts: dict[int, int] = {}
        for _, b, _ in near:
            counts[b] = counts.get(b, 0) + 1
        seen: dict[int, int] = {}
        keep, add, chosen = current.key, self.add_distance, set()
        for _, b, distance in near:
            seen[b] = seen.get(b, 0) + 1
            name = body_names[b] if counts[b] == 1 else f"{body_names[b]}[{seen[b]}]"
            if name in keep or distance <= add:
                chosen.add(name)
        return chosen == keep

    def _next_from_contacts(self, query, plant_context, current, layout):
        found = contacts_from_query(self.plant, plant_context, query, self.object_body, float(self.drop_distance),
                                     stacklevel=4, layout=layout)
        return self.next_set(current, found)

    def find(self, plant_context) -> list:
        """Contacts within ``drop_distance`` at ``plant_context`` (whose geometry port holds a query)."""
        return find_contacts(self.plant, plant_context, self.object_body, distance_tol=self.drop_distance)

    def next_set(self, current: ContactSet, found) -> ContactSet | None:
        """The next set from the current one and :meth:`find`'s contacts; None when unchanged."""
        keep = set(current.names)
        chosen = [c for c in found if c.name in keep or c.distance <= self.add_distance]
        if {c.name for c in chosen} == keep:
            return None
        return ContactSet(chosen)

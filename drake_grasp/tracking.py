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
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.multibody.plant import MultibodyPlant

from drake_grasp.contacts import find_contacts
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

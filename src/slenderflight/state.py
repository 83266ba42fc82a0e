"""The one place that names the state vector and its slices.

Generalised coordinates (paper Sec. 2.5), in this order::

    q = (X, Y, theta1..thetaN, eta1_1..eta1_n1, ..., etaN_1..etaN_nN)

for a chain of N sections (tail to nose; two in the case schema: ``theta1, theta2,
eta1_*, eta2_*``).

* ``X, Y`` - position of the reference point (the first joint; the nose of a single
  section) in the inertial frame [m]; X horizontal downrange, Y up (altitude).
* ``theta_j`` - pitch angle of section j's body frame, measured from the inertial X axis,
  positive nose up [rad].
* ``eta_j_i`` - modal coordinate of mode i of section j, equal to that mode's tip
  deflection [m] (modes are normalised to unit tip deflection).

The first-order state is ``y = (q, q_dot)``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StateLayout:
    """Index map of the state vector for given mode counts per section."""

    n_modes: tuple[int, ...]

    @property
    def n_sections(self) -> int:
        return len(self.n_modes)

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates."""
        return 2 + len(self.n_modes) + sum(self.n_modes)

    @property
    def n_state(self) -> int:
        """Length of the first-order state ``(q, q_dot)``."""
        return 2 * self.n_dof

    X = 0
    Y = 1

    @staticmethod
    def theta(section: int) -> int:
        """Index of the pitch angle of ``section`` (0 the aft one)."""
        return 2 + section

    def eta(self, section: int) -> slice:
        """Slice of the modal coordinates of ``section`` within q."""
        start = 2 + len(self.n_modes) + sum(self.n_modes[:section])
        return slice(start, start + self.n_modes[section])

    def rate(self, index: int | slice) -> int | slice:
        """The index in ``y`` of the rate of coordinate ``index``."""
        if isinstance(index, slice):
            return slice(index.start + self.n_dof, index.stop + self.n_dof)
        return index + self.n_dof

    def coordinate_names(self) -> list[str]:
        """Names of q, e.g. ``['X', 'Y', 'theta1', 'theta2', 'eta1_1', ...]``."""
        names = ["X", "Y", *(f"theta{j + 1}" for j in range(len(self.n_modes)))]
        for j, n in enumerate(self.n_modes):
            names += [f"eta{j + 1}_{i + 1}" for i in range(n)]
        return names

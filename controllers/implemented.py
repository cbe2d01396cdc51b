"""The multipliers of the digital loop that runs: the torque held over each control period.

:func:`~controllers.synthesis.stabilize` also lifts the transverse linearisation with the
transverse input v held (``sampled_multipliers_abs``, the textbook sampled-data analysis). A
digital controller holds the plate torque u instead, and v = K1 u + P1 then moves with the
state within each hold; at a 10 ms hold that makes the loop's dominant multiplier 10 % larger
than the v-held lifting says (surov2015, gamma = 1000: 0.052 against 0.047).

Here the implemented law itself is linearised: the controller (with its prediction and its
saturation, exactly as it runs) computes the torque at the start of each hold, the generalized
model is integrated over the hold at that torque (RK4 at steps of at most 1 ms, by
:func:`~butterfly_mj.model.sampled_sim.simulate_sampled`), and central differences in the
coordinates (phi, y, y', z) give the hold's 4 x 4 Jacobian. The period is cut into
N = round(T/h) holds starting on the planned orbit, all N Jacobians are taken in one batched
hold, and their product
is the loop's monodromy over one period. Of its four eigenvalues one belongs to the phase: the
sampled loop is not invariant under a shift along the orbit (the samples fall elsewhere), so
the phase is not neutral and its multiplier is near, not at, 1 (0.96-1.04 at 10 ms, within
0.1 % of 1 at 1 ms). The other three are the transverse multipliers of the loop that runs.

Against a finite difference of the nonlinear loop over one period (surov2015; the test), the
dominant transverse multiplier agrees to 0.8 % at a 10 ms hold with gamma = 1000 (0.05240
against 0.05188-0.05209 from 4 start phases) and to 0.04 % at 1 ms. The measurement itself
depends on the phase the loop starts at relative to its samples, because the loop's phase
drifts against the clock: at 10 ms with gamma = 100 it spreads over 0.0562-0.0586 (4 %) and
the linearisation along the planned orbit (0.0564) sits 2.3 % under its mean.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from butterfly_mj.planning.orbit import PeriodicOrbit
from controllers.transverse import TransverseModel

__all__ = ["ImplementedMultipliers", "implemented_multipliers"]

Array = NDArray[np.float64]

#: Longest RK4 step inside one hold [s]: the model's data vary on the scale of the orbit.
MAX_STEP = 1e-3


@dataclasses.dataclass(frozen=True)
class ImplementedMultipliers:
    """Multipliers of the held-torque loop over one period.

    Attributes
    ----------
    transverse : ndarray, shape (3,), complex
        The transverse multipliers, by decreasing modulus.
    phase : complex
        The phase's multiplier (1 for a continuous law; near 1 for a digital one).
    hold : float
        The hold the period was cut into, T / round(T / h) [s].
    monodromy : ndarray, shape (4, 4)
        The product of the holds' Jacobians in (phi, y, y', z).
    """

    transverse: NDArray[np.complex128]
    phase: complex
    hold: float
    monodromy: Array

    #: The keys :meth:`summary` writes.
    KEYS: ClassVar[tuple[str, ...]] = (
        "implemented_multipliers_abs", "implemented_phase_multiplier_abs", "implemented_hold_s",
    )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """The JSON keys of ``butterfly-mj stabilize``."""
        values = (np.abs(self.transverse).tolist(), abs(self.phase), self.hold)
        return dict(zip(self.KEYS, values, strict=True))


def implemented_multipliers(
    orbit: PeriodicOrbit, law: Any, hold: float, *, step: float = 1e-6
) -> ImplementedMultipliers:
    """Linearise the digital loop (torque held for ``hold`` seconds) over one period.

    Parameters
    ----------
    orbit : PeriodicOrbit
    law : callable
        The controller as it runs: ``law(states (n, 4)) -> torques (n,)`` [N m].
    hold : float
        Control (hold) period h [s]; the period is cut into round(T / h) equal holds.
    step : float
        Central-difference step in phi [rad], y [rad], y' and z [rad/s].

    Returns
    -------
    ImplementedMultipliers

    Raises
    ------
    UserInputError
        If ``hold`` is not positive or longer than half the period.
    """
    period = orbit.period
    if not (math.isfinite(hold) and 0 < hold <= 0.5 * period):
        raise UserInputError(
            f"hold: must be positive and at most half the period ({0.5 * period:.4g} s),"
            f" got {hold!r}"
        )
    n = round(period / hold)
    h = period / n
    coords = TransverseModel(orbit)
    model = GeneralizedModel(orbit.reduced.params, orbit.reduced.geometry)
    base = np.zeros((n, 4))
    base[:, 0] = orbit.phi_of_time(np.arange(n) * h)
    offsets = step * np.concatenate([np.eye(4), -np.eye(4)])  # (8, 4): +e_j then -e_j
    start = (base[:, None, :] + offsets[None]).reshape(-1, 4)
    run = simulate_sampled(model, law, coords.state(start[:, 0], start[:, 1:]), h,
                           control_period=h, substeps=math.ceil(h / MAX_STEP - 1e-9),
                           unilateral=False, forces=False)  # fmt: skip
    phi, x_perp = coords.coordinates(run.states[:, -1])
    end = np.column_stack([phi, x_perp]).reshape(n, 8, 4)
    jacobians = np.swapaxes(end[:, :4] - end[:, 4:], 1, 2) / (2 * step)  # [i][:, j] = d out/d e_j
    monodromy = np.eye(4)
    for jacobian in jacobians:  # an ordered product of matrices: no library call does it
        monodromy = jacobian @ monodromy
    values, vectors = np.linalg.eig(monodromy)
    # The phase's eigenvector points along phi (the orbit's own direction in these coordinates).
    phase = int(np.argmax(np.abs(vectors[0]) / np.linalg.norm(vectors, axis=0)))
    rest = np.delete(values, phase)
    return ImplementedMultipliers(rest[np.argsort(-np.abs(rest))], complex(values[phase]), h,
                                  monodromy)  # fmt: skip

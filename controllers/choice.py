"""The controller a campaign spec names (``[base] controller``), designed on its nominal robot.

>>> from butterfly_mj.runs.campaign import shipped_spec
>>> law = design_for_spec(shipped_spec("balance-roa"))
>>> type(law).__name__, law.equilibrium.phi
('BalanceLQR', 0.0)
"""

from __future__ import annotations

from typing import Any

__all__ = ["design_for_spec"]


def design_for_spec(spec: Any, *, cache: bool = True) -> Any:
    """The one controller of the campaign ``spec`` (a
    :class:`~butterfly_mj.runs.campaign.CampaignSpec`), designed on the nominal robot at the
    episodes' control rate: an orbital law of :data:`~controllers.orbital.ORBITAL` on the
    transverse LQR of ``[base] vhc`` (``Q``, ``gains``), ``swingup``: the swing-up law on that
    LQR (:mod:`controllers.swingup`), or ``balance``: the balancing LQR at ``[base]
    equilibrium`` (default ``waist``)."""
    kind = spec.controller_kind
    if kind == "balance":
        from controllers.balance import design_balance

        where = str(spec.base.get("equilibrium", "waist"))
        return design_balance(spec.nominal(), where, control_rate=spec.config().control_rate)
    from controllers.synthesis import ControlSettings, stabilize

    if kind == "swingup":
        from controllers.swingup import swing_up

        settings = ControlSettings(**spec.control_settings())
        return swing_up(stabilize(spec.orbit(), settings, cache=cache).controller)
    settings = ControlSettings(**spec.control_settings(), controller=kind)
    return stabilize(spec.orbit(), settings, cache=cache).controller

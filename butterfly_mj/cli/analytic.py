"""Commands of the analytic pipeline: verify, plan, design, stabilize, simulate."""

from __future__ import annotations

import argparse

from butterfly_mj.cli import options
from butterfly_mj.cli.options import add_outputs, add_vhc, command, deliver, orbit_spec, params_from
from butterfly_mj.fields import add_option, add_options, from_args

__all__ = ["register", "add_control", "synthesize_from"]


def add_control(p: argparse.ArgumentParser, *, q_default: str = "1,1,1", rate: bool = True) -> None:
    """The controller options; ``rate``: also --control-rate (else taken with the episode's)."""
    from controllers.synthesis import ControlSettings

    g = p.add_argument_group("controller")
    names = ["controller", "solver", "gamma", "fourier", "samples", "torque_limit", "gains"]
    add_options(g, ControlSettings, names + (["control_rate"] if rate else []))
    add_option(g, "--Q", q_default, "diagonal LQR state weight q1,q2,q3", kind=str)


def synthesize_from(args: argparse.Namespace, params):
    """(orbit, Stabilization) for the orbit and controller options of ``args``."""
    from controllers.synthesis import ControlSettings, stabilize

    settings = from_args(ControlSettings, args, Q=ControlSettings.parse_Q(args.Q))
    orbit = orbit_spec(args).plan(params)  # settings are validated before the orbit is planned
    with options.bar(args, None, f"gains ({settings.solver})", unit="s", delay=2.0) as progress:
        return orbit, stabilize(orbit, settings, cache=True, progress=progress.update)


def cmd_verify(args: argparse.Namespace) -> int:
    """The report's model verification scenarios (Sec. 2.5).

    The constrained excessive-coordinate model from the report's state (2.28): the ball glued to
    the plates (a pendulum, against its elliptic-integral period) or the plates held (the ball
    rolling); --phi0 and --tilt start it elsewhere (at rest)."""
    from butterfly_mj.studies.verify import VerifySettings, verify_report

    settings = from_args(VerifySettings, args)
    return deliver(args, verify_report(params_from(args), args.scenario, settings))


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a periodic orbit on a VHC (report ch. 3).

    Reduced dynamics, condition 3.7, equilibria, the orbit by two methods, contact forces and
    torque along it, feasibility. Exit 2 when the VHC or speed admits no rotation, or the orbit
    breaks a feasibility bound (the message says where and why; --allow-infeasible reports it)."""
    from butterfly_mj.planning.feasibility import FeasibilityBounds
    from butterfly_mj.planning.report import plan_report

    bounds = from_args(FeasibilityBounds, args)
    report = plan_report(params_from(args), orbit_spec(args), bounds,
                         allow_infeasible=args.allow_infeasible)  # fmt: skip
    return deliver(args, report)


def cmd_design(args: argparse.Namespace) -> int:
    """Search the VHC families for the slowest feasible orbit.

    Grid search plus Nelder-Mead over the report's family and eq. 3.10's for the lowest max phi'
    subject to condition 3.7, F_n >= FN_MIN m g, the friction the two tilted rim contacts need
    |F_s| cos(beta)/F_n <= FRICTION_MAX, a separatrix margin
    and a speed floor (about 10 s). --robust: the preset must meet them planned on every
    corner of a parameter box (--box), the slowest such orbit wins."""
    from butterfly_mj.planning.design import DesignSettings, grid_size, parse_box
    from butterfly_mj.planning.report import design_report

    box = parse_box(args.box)  # checked even without --robust: a typo is refused before the search
    settings = from_args(DesignSettings, args, robust_box=box if args.robust else (),
                         families=args.families)  # fmt: skip
    with options.bar(args, grid_size(settings), "design", unit="orbit") as progress:
        report = design_report(params_from(args), settings, top=args.top, progress=progress.update,
                               refine=not args.no_refine)  # fmt: skip
    return deliver(args, report, quiet=True)


def cmd_stabilize(args: argparse.Namespace) -> int:
    """Periodic transverse-LQR gains for an orbit, with Floquet analysis (report ch. 4).

    Transverse linearisation along the orbit, periodic gains (reference Riccati, the report's
    convex Fourier LMI, or the Appendix A Lyapunov synthesis), the LTV controllability Gramian
    and the Floquet multipliers. Exit 1 if no stabilising gain is found."""
    from controllers.report import stabilize_report

    orbit, result = synthesize_from(args, params_from(args))
    return deliver(args, stabilize_report(orbit, result, orbit_spec(args).describe()))


def cmd_simulate(args: argparse.Namespace) -> int:
    """Closed loop of the analytic constrained model.

    Simulate the constrained (excessive-coordinate) model under the transverse controller,
    starting on the orbit or at rest (q = 0, all velocities zero)."""
    from butterfly_mj.studies.closed_loop import simulate_report

    params = params_from(args)
    orbit, result = synthesize_from(args, params)
    vhc = orbit_spec(args).describe()
    kw = dict(duration=args.duration, tol=args.tol, mu=args.friction_max)
    periods = args.duration / (result.controller.hold_period or args.duration)  # digital loops
    with options.bar(args, periods, "simulate", unit="period") as progress:
        report = simulate_report(params, orbit, result.controller, vhc, start=args.start,
                                 progress=progress.update, **kw)  # fmt: skip
    return deliver(args, report)


def register(sub: argparse._SubParsersAction) -> None:
    from butterfly_mj.planning.design import DesignSettings
    from butterfly_mj.planning.feasibility import FeasibilityBounds
    from butterfly_mj.studies.verify import VerifySettings

    p = command(sub, "verify", cmd_verify)
    p.add_argument("scenario", choices=["fixed-ball", "fixed-plates"])
    add_options(p, VerifySettings)
    add_outputs(p)
    p = command(sub, "plan", cmd_plan)
    add_vhc(p)
    g = p.add_argument_group("feasibility (exit 2 when an orbit breaks them)")
    add_options(g, FeasibilityBounds)
    g.add_argument("--allow-infeasible", action="store_true", help="plan it anyway (exit 0)")
    add_outputs(p)
    p = command(sub, "design", cmd_design)
    add_options(p, DesignSettings, ["min_margin", "phidot_floor", "fn_min_over_mg", "friction_max"])
    add_option(p, "--families", "report,surov2015", "families to search", kind=str)
    add_option(p, "--top", 10, "candidates to print and save", lo=1, hi=10000, kind=int)
    p.add_argument("--robust", action="store_true", help="feasible over the whole --box")
    add_option(p, "--box", "m=0.1,R_b=0.1,rim_delta2=0.1", "NAME=FRACTION,... (--robust)", kind=str)
    p.add_argument("--no-refine", action="store_true", help="skip the Nelder-Mead refinement")
    add_outputs(p, plot=False)
    for name, func in (("stabilize", cmd_stabilize), ("simulate", cmd_simulate)):
        p = command(sub, name, func)
        if name == "simulate":
            models = dict(choices=["analytic"], default="analytic")
            p.add_argument("--model", help="MuJoCo episodes: `butterfly-mj episode`", **models)
            p.add_argument("--start", choices=["orbit", "rest"], default="orbit")
            add_option(p, "--duration", 10.0, "simulated time [s]", lo=0.1, hi=600)
            add_option(p, "--tol", 1e-3, "converged below this |x_perp|", lo=0, hi=10, open_lo=True)
            add_options(p, FeasibilityBounds, ["friction_max"])  # a slip verdict past it
        add_vhc(p)
        add_control(p)
        add_outputs(p)

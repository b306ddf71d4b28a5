"""Stage ``figures``: draw one figure of the paper (or one of the extra figures) from artifacts.

One Snakemake job per figure (``workflow/rules/figures.smk``). :data:`FIGURES`
maps each figure name (the paper's label with ``:`` → ``_``) to the
``(case, stage)`` pairs whose artifacts it reads; the rule turns each pair into
inputs named ``<case>_<stage>_<output>`` (``pinnpce.config.artifact_paths``),
e.g. ``burgers_project_fields`` or ``ns_smpc_closed_loop``.

params (``pinnpce.config.stage_params(config, None, "figures", figure=...)``):
``{"figure": name, "cases": [...], <case>: <that case's whole config section>}``;
outputs: ``pdf`` and ``png`` (``results/figures/<name>.{pdf,png}``). The figure
options are read from the case sections (the PCE order P marked on the decay
plots, ``<case>.smpc.report_times`` for the control insets: config.yaml has the
paper's 1, 2, 3 and 0.5, 1.0, 1.5); the other times shown are the paper's (t = 1, 3, 5
for Burgers and Navier–Stokes, 0.5, 1.0, 1.5 for KdV), dropped with a warning where a
config shortens the horizon.

A figure whose optional dataset is missing (a producer that does not write a
sweep, say) still renders, with the panel saying what is missing and which
setting makes it; a missing *required* artifact or dataset fails with
:class:`pinnpce.io.ArtifactError` naming the path and the rule to run.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pinnpce.pdes import CASES as PDE_CASES

__all__ = ["FIGURES", "FIGURE_SPECS", "FigureSpec", "figure_applies", "run"]

LOGGER = logging.getLogger("pinnpce")

#: Cases with per-case extra figures: every registered PDE case (a case module added to
#: pinnpce/pdes or to a package of PINNPCE_CASE_PACKAGES gets them too, with captions
#: generated from _CASE_CAPTIONS): its forward moments vs the reference (fig_forward_<case>),
#: its controlled state (fig_controlled_<case>), violation rates, time to accuracy, speedup,
#: error budget, online learning and, where it runs the stage, the actuator sweep. One figure per
#: case keeps each figure's inputs to the case it draws, so a case can be dropped from the
#: config (figures.smk then drops them).
EXTRA_FIGURE_CASES: tuple[str, ...] = tuple(PDE_CASES)


@dataclass(frozen=True)
class FigureContext:
    """What a drawing function receives: the stage params, input and output paths."""

    name: str
    params: Mapping[str, Any]
    inputs: Mapping[str, Path]
    outputs: Sequence[Path]

    def artifact(self, case: str, stage: str, output: str) -> Path:
        """The input path ``<case>_<stage>_<output>`` (a clear error when the rule lacks it)."""
        key = f"{case}_{stage}_{output}"
        if key not in self.inputs:
            raise ValueError(
                f"figure {self.name}: input {key!r} was not given (inputs: "
                f"{', '.join(sorted(self.inputs)) or 'none'}); the rule must pass "
                f"--input {key}=results/{case}/.../<file> (pinnpce.config.artifact_paths)"
            )
        return Path(self.inputs[key])

    def section(self, case: str, name: str) -> Mapping[str, Any]:
        """``params[case][name]`` (``{}`` when the config omits it)."""
        case_section = self.params.get(case) or {}
        value = case_section.get(name) if isinstance(case_section, Mapping) else None
        return value if isinstance(value, Mapping) else {}

    def report_times(self, case: str) -> list[float]:
        """``<case>.smpc.report_times`` (the SMPC's per-time metrics; config.yaml has the
        paper's inset times). Raises ValueError naming the key when it is not set."""
        times = self.section(case, "smpc").get("report_times")
        if isinstance(times, list | tuple) and times:
            return [float(t) for t in times]
        raise ValueError(f"figure {self.name}: {case}.smpc.report_times is not set (the "
                         "times of the control insets); set it in the config, e.g. "
                         "report_times: [1.0, 2.0, 3.0]")

    def order(self, case: str) -> int | None:
        """The operational PCE order P of ``case`` (``<case>.pce.order``), if configured."""
        order = self.section(case, "pce").get("order")
        return int(order) if isinstance(order, int) and not isinstance(order, bool) else None


@dataclass(frozen=True)
class FigureSpec:
    """One figure: the artifacts it reads and the function that draws it.

    ``caption``: the report caption (reStructuredText, without the leading name and path)
    of a per-case figure, generated with the case's name; ``None`` for the paper figures,
    whose captions are the hand-written ``workflow/report/<name>.rst``. ``single_xi``: the
    figure draws a one-parameter quantity (the error budget of the 1-D validation), so a run
    whose case has M > 1 uncertain parameters leaves it out (:func:`figure_applies`);
    ``multi_xi``: the figure draws an M > 1 quantity (the Sobol indices), so only a run
    whose drawn cases all have M > 1 includes it.
    """

    needs: tuple[tuple[str, str], ...]
    draw: Callable[[FigureContext], list[Path]]
    description: str
    caption: str | None = None
    single_xi: bool = False
    multi_xi: bool = False

    def report_caption(self, name: str, pdf: str | Path) -> str | None:
        """The generated caption ``**name** (pdf). caption`` (None for a paper figure)."""
        return None if self.caption is None else f"**{name}** ({pdf}). {self.caption}"


def _burgers_analysis(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.forward import fig_Burgers_analysis

    return fig_Burgers_analysis(ctx.artifact("burgers", "project", "fields"),
                                ctx.artifact("burgers", "reference", "fields"), ctx.outputs,
                                validation=ctx.artifact("burgers", "validate", "validation"))


def _kdv_analysis(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.forward import fig_kdv_analysis

    return fig_kdv_analysis(ctx.artifact("kdv", "project", "fields"),
                            ctx.artifact("kdv", "reference", "fields"), ctx.outputs,
                            validation=ctx.artifact("kdv", "validate", "validation"))


def _pce_decay(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.decay import fig_pce_decay

    return fig_pce_decay(ctx.artifact("burgers", "decay", "decay"), ctx.outputs,
                         order=ctx.order("burgers"))


def _burgers_control(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.control import fig_Burgers_control

    return fig_Burgers_control(ctx.artifact("burgers", "smpc", "closed_loop"), ctx.outputs,
                               times=ctx.report_times("burgers"))


def _kdv_control(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.control import fig_kdv_control

    return fig_kdv_control(ctx.artifact("kdv", "smpc", "closed_loop"), ctx.outputs,
                           times=ctx.report_times("kdv"))


def _ns_forward_mean(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.forward import fig_NS_forward_mean

    return fig_NS_forward_mean(ctx.artifact("ns", "project", "fields"), ctx.outputs)


def _ns_forward_std(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.forward import fig_NS_forward_std

    return fig_NS_forward_std(ctx.artifact("ns", "project", "fields"), ctx.outputs)


def _ns_pce_validation(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.navier_stokes import fig_NS_pce_validation

    return fig_NS_pce_validation(ctx.artifact("ns", "validate", "validation"),
                                 ctx.artifact("ns", "decay", "decay"), ctx.outputs,
                                 order=ctx.order("ns"))


def _ns_control_performance(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.navier_stokes import fig_NS_control_performance

    return fig_NS_control_performance(ctx.artifact("ns", "smpc", "closed_loop"), ctx.outputs)


def _ns_controlled_mean(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.navier_stokes import fig_NS_controlled_mean

    return fig_NS_controlled_mean(ctx.artifact("ns", "smpc", "closed_loop"), ctx.outputs,
                                  fields=ctx.artifact("ns", "project", "fields"))


def _ns_tracking_error_fields(ctx: FigureContext) -> list[Path]:
    from pinnpce.plotting.navier_stokes import fig_NS_tracking_error_fields

    return fig_NS_tracking_error_fields(ctx.artifact("ns", "smpc", "closed_loop"), ctx.outputs,
                                        fields=ctx.artifact("ns", "project", "fields"))


def _violation_rates(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.violation import fig_violation_rates

        return fig_violation_rates(ctx.artifact(case, "smpc", "closed_loop"), ctx.outputs,
                                   case=case)

    return draw


def _time_to_accuracy(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.training import fig_time_to_accuracy

        return fig_time_to_accuracy(ctx.artifact(case, "train", "log_h5"), ctx.outputs,
                                    case=case)

    return draw


def _speedup_vs_samples(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.speedup import fig_speedup_vs_samples

        return fig_speedup_vs_samples(ctx.artifact(case, "baseline", "baseline"),
                                      ctx.artifact(case, "smpc", "closed_loop"), ctx.outputs,
                                      case=case)

    return draw


def _learning(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.learning import fig_learning

        return fig_learning(ctx.artifact(case, "smpc", "closed_loop"), ctx.outputs, case=case)

    return draw


def _actuator_sweep(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.actuators import fig_actuator_sweep

        return fig_actuator_sweep(ctx.artifact(case, "actuator_sweep", "sweep"), ctx.outputs,
                                  case=case)

    return draw


def _forward_case(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.case_figures import fig_forward_case

        return fig_forward_case(ctx.artifact(case, "project", "fields"),
                                ctx.artifact(case, "reference", "fields"), ctx.outputs,
                                case=case)

    return draw


def _controlled_case(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.case_figures import fig_controlled_case

        times = ctx.section(case, "smpc").get("report_times")
        return fig_controlled_case(ctx.artifact(case, "smpc", "closed_loop"), ctx.outputs,
                                   case=case, times=[float(t) for t in times] if times else None)

    return draw


def _error_budget(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.error_budget import fig_error_budget

        return fig_error_budget(ctx.artifact(case, "validate", "validation"), ctx.outputs,
                                case=case)

    return draw


def _sobol_case(case: str) -> Callable[[FigureContext], list[Path]]:
    def draw(ctx: FigureContext) -> list[Path]:
        from pinnpce.plotting.sobol import fig_sobol_case

        return fig_sobol_case(ctx.artifact(case, "validate", "validation"), ctx.outputs,
                              case=case)

    return draw


#: Every figure: name -> what it reads and how it is drawn.
FIGURE_SPECS: dict[str, FigureSpec] = {
    "fig_Burgers_analysis": FigureSpec(
        (("burgers", "project"), ("burgers", "reference"), ("burgers", "validate")),
        _burgers_analysis,
        "PINN-PCE mean vs reference mean at t = 1, 3, 5; inset: relative L2 error over time"),
    "fig_pce_decay": FigureSpec(
        (("burgers", "decay"),), _pce_decay,
        "coefficient norms vs |alpha|+1 (N_s = 15), tail fit r_fit"),
    "fig_Burgers_control": FigureSpec(
        (("burgers", "smpc"),), _burgers_control,
        "control input over time; insets at t = 1, 2, 3: mean state and relative error"),
    "fig_kdv_analysis": FigureSpec(
        (("kdv", "project"), ("kdv", "reference"), ("kdv", "validate")), _kdv_analysis,
        "PINN-PCE mean vs reference mean at t = 0.5, 1.0, 1.5; inset: relative L2 error"),
    "fig_kdv_control": FigureSpec(
        (("kdv", "smpc"),), _kdv_control,
        "control input over time; insets at t = 0.5, 1.0, 1.5: mean state and relative error"),
    "fig_NS_forward_mean": FigureSpec(
        (("ns", "project"),), _ns_forward_mean, "E[u], E[v] at t = 1, 3, 5"),
    "fig_NS_forward_std": FigureSpec(
        (("ns", "project"),), _ns_forward_std, "Std[u], Std[v] at t = 1, 3, 5"),
    "fig_NS_pce_validation": FigureSpec(
        (("ns", "validate"), ("ns", "decay")), _ns_pce_validation,
        "(a) mean amplitude PCE vs MC (b) std (c) relative discrepancies (d) coefficient decay"),
    "fig_NS_control_performance": FigureSpec(
        (("ns", "smpc"),), _ns_control_performance,
        "(a) amplitudes (b) control input (c) expected tracking error with/without control"),
    "fig_NS_controlled_mean": FigureSpec(
        (("ns", "smpc"), ("ns", "project")), _ns_controlled_mean,
        "controlled E[u], E[v] at t = 1, 3, 5"),
    "fig_NS_tracking_error_fields": FigureSpec(
        (("ns", "smpc"), ("ns", "project")), _ns_tracking_error_fields,
        "|E[u] - u_ref|, |E[v] - v_ref| at t = 1, 3, 5"),
}
#: The report caption of each per-case figure kind (``{case}``: the case's name).
_CASE_CAPTIONS: dict[str, str] = {
    "fig_forward": (
        "Forward uncertainty propagation of case {case}: the PINN-PCE mean and standard "
        "deviation of the first field component against the reference moments (the "
        "high-fidelity solutions at the same N_s Gauss nodes, the same quadrature) at t = T/3, "
        "2T/3 and T. 1D: (a) the means, the PINN-PCE band mean +- 2 std shaded, (b) the "
        "standard deviations, reference dotted; 2D: PINN-PCE and reference mean and std fields "
        "in rows. The title gives the largest relative L2 error of the mean over x. (Not in "
        "the paper; the paper's cases also have their paper figures.)"),
    "fig_controlled": (
        "The controlled state of case {case} under the PINN-PCE SMPC (the smpc stage's closed "
        "loop). A field state: the applied input over time, with insets at "
        "{case}.smpc.report_times of the PINN-PCE mean E[u] (blue), the reference u_ref "
        "(dashed), the controlled plant's mean (dotted green) and the pointwise relative error "
        "abs((E[u] - u_ref)/E[u]) (orange, log scale). A mode-amplitude state: (a) the controlled "
        "E[A] +- 2 Std[A], the uncontrolled E[A] and A_ref over time, (b) the applied input. "
        "(Not in the paper.)"),
    "fig_violation_rates": (
        "Closed-loop chance-constraint violations of case {case}. (a) At each step, the "
        "fraction of true-xi plant trajectories violating a constraint row (max over rows), "
        "for the closed loop with the PCE-tightened constraint (eq. smpc_chance_tightened) and "
        "with the nominal one; the dotted line is the risk level delta that each chance "
        "constraint allows. (b) The violation rate (max over steps and rows) against delta "
        "with the diagonal rate = delta (one point per controller when the configuration runs "
        "a single delta). (Not in the paper.)"),
    "fig_time_to_accuracy": (
        "Time to accuracy of the PINN training for case {case}: the validation relative L2 "
        "error (max over the Gauss nodes, on the train stage's validation grid) against "
        "training wall time, with the training loss on the right axis and the first time each "
        "threshold is reached listed. Wall times were measured on the machine that ran the "
        "workflow. (Not in the paper.)"),
    "fig_speedup_vs_samples": (
        "Monte Carlo SMPC against PINN-PCE SMPC for case {case}, same problem, optimizer and "
        "machine, timed in the same run: the per-update solve times of the PINN-PCE SMPC and "
        "of each Monte Carlo variant (a: the paper's solvers per sample, b: the PINN-PCE "
        "predictor over the samples, c: moments precomputed offline; hatched = extrapolated "
        "from the timed updates) at the configured number of samples (left), and the online "
        "speedup against the number of samples N (right; hollow markers are extrapolated; "
        "dashed lines proportional to N are guides, not measurements). (Not in the paper.)"),
    "fig_error_budget": (
        "Error budget of Theorem lem:pce_truncation for case {case}: each term estimated "
        "(truncation, quadrature, PINN), as it enters the bound, the bound in the corrected "
        "form and in the paper's form, and the measured L2(D x Xi) error of the PINN-PCE "
        "surrogate (dashed line). A bound bar ending left of the dashed line does not hold. "
        "(Not in the paper.)"),
    "fig_sobol": (
        "Sobol indices of case {case} (M > 1 uncertain parameters; beyond the paper): the "
        "space-aggregated first-order (a) and total (b) index of each parameter, the share of "
        "the integral over x of the field's variance (on the spatial points of the Monte "
        "Carlo grid), summed over the compared components, at the validate report times; "
        "the PINN-PCE indices from the coefficients (lines), the closed form projected on "
        "the same rule and basis (hollow squares) and the pick-freeze Monte Carlo estimate "
        "of the closed form (Saltelli first order, Jansen total, validate.mc_samples "
        "draws) with its CLT 95 % interval (error bars). (Not in the paper.)"),
    "fig_learning": (
        'Online Bayesian learning of xi in the measured-state SMPC of case {case} '
        '(smpc.feedback: measured, smpc.measurement.learning; beyond the paper). (a) The '
        'posterior mean +- 2 sigma of xi after each update for four true-xi plants spread over '
        'the prior U[-1, 1], against their true xi (dashed); the posterior is p(xi | y_0:k) '
        'through the PINN-PCE surrogate, represented by its N_s-point Gauss rule. (b) The back-'
        'off of the tightened chance constraint at smpc.chance.delta over time, split into the '
        "quantile term (the (1 - delta) quantile of the row's PCE under the posterior for "
        'quantile: pce; median over plants and rows, 10-90 % band), the surrogate-error margin '
        '||C_j|| eps_P and the estimate-noise term. (c) The tracking error over time with and '
        'without learning (NS: the expected squared amplitude error; Burgers/KdV: the relative '
        'L2 error of the mean over x), the expectation over the N_s Gauss-node plants. (Not in '
        'the paper.)'),
    "fig_actuator_sweep": (
        'Distributed actuation in the measured-state SMPC of case {case} (smpc.actuators.sweep;'
        ' beyond the paper, whose uniform input U(t) only sets the spatial mean and translates '
        'the wave). (a) The relative L2 tracking error ||E[u](tau) - u_ref(tau)||_2 / '
        '||u_ref(tau)||_2 at each report time tau against the number of actuators (1 uniform, '
        'then Fourier modes): the closed loop (solid) and the best open-loop bound of the same '
        'actuator set (dashed: the whole-horizon optimum on the PINN-PCE model under the prior,'
        ' applied to the plants). (b) The controlled mean of the largest actuator set against '
        'u_ref at the report times (thin dashed: the open-loop optimum). E is the Gauss '
        'quadrature over the N_s node plants, each under its own measured loop. (Not in the '
        'paper.)'),
}
for _case in EXTRA_FIGURE_CASES:
    FIGURE_SPECS[f"fig_forward_{_case}"] = FigureSpec(
        ((_case, "project"), (_case, "reference")), _forward_case(_case),
        "PINN-PCE mean and std vs the reference moments at t = T/3, 2T/3, T",
        _CASE_CAPTIONS["fig_forward"].format(case=_case))
    FIGURE_SPECS[f"fig_controlled_{_case}"] = FigureSpec(
        ((_case, "smpc"),), _controlled_case(_case),
        "the controlled state (E[u] vs u_ref at the report times, or E[A] vs A_ref) and the "
        "applied input",
        _CASE_CAPTIONS["fig_controlled"].format(case=_case))
    FIGURE_SPECS[f"fig_violation_rates_{_case}"] = FigureSpec(
        ((_case, "smpc"),), _violation_rates(_case),
        "closed-loop chance-constraint violation rate vs risk level delta",
        _CASE_CAPTIONS["fig_violation_rates"].format(case=_case))
    FIGURE_SPECS[f"fig_time_to_accuracy_{_case}"] = FigureSpec(
        ((_case, "train"),), _time_to_accuracy(_case),
        "validation relative L2 error of the PINN vs training wall time",
        _CASE_CAPTIONS["fig_time_to_accuracy"].format(case=_case))
    FIGURE_SPECS[f"fig_speedup_vs_samples_{_case}"] = FigureSpec(
        ((_case, "baseline"), (_case, "smpc")), _speedup_vs_samples(_case),
        "Monte Carlo SMPC solve time and speedup vs number of Monte Carlo samples",
        _CASE_CAPTIONS["fig_speedup_vs_samples"].format(case=_case))
    FIGURE_SPECS[f"fig_error_budget_{_case}"] = FigureSpec(
        ((_case, "validate"),), _error_budget(_case),
        "terms of Theorem lem:pce_truncation, the bound and the measured error",
        _CASE_CAPTIONS["fig_error_budget"].format(case=_case), single_xi=True)
    FIGURE_SPECS[f"fig_sobol_{_case}"] = FigureSpec(
        ((_case, "validate"),), _sobol_case(_case),
        "first and total Sobol indices per parameter over time: PINN-PCE vs pick-freeze MC",
        _CASE_CAPTIONS["fig_sobol"].format(case=_case), multi_xi=True)
    FIGURE_SPECS[f"fig_learning_{_case}"] = FigureSpec(
        ((_case, "smpc"),), _learning(_case),
        "online learning of xi: posterior mean +- 2 sigma vs the true xi, the back-off's "
        "quantile and eps_P terms over time, tracking error with and without learning",
        _CASE_CAPTIONS["fig_learning"].format(case=_case), single_xi=True)  # plots one xi
    if callable(getattr(PDE_CASES[_case], "actuator_shapes", None)):
        FIGURE_SPECS[f"fig_actuator_sweep_{_case}"] = FigureSpec(
            ((_case, "actuator_sweep"),), _actuator_sweep(_case),
            "tracking error vs number of actuators (closed loop and best open-loop bound), "
            "the largest set's controlled mean vs u_ref at the report times",
            _CASE_CAPTIONS["fig_actuator_sweep"].format(case=_case))

#: name -> the (case, stage) pairs whose artifacts the figure reads (figures.smk, cli.py).
FIGURES: dict[str, list[tuple[str, str]]] = {
    name: list(spec.needs) for name, spec in FIGURE_SPECS.items()
}


def figure_applies(name: str, case_stages: Mapping[str, Sequence[str]],
                   multi_xi: Collection[str] = ()) -> bool:
    """Whether figure ``name`` is part of a run whose cases run ``case_stages`` (case -> its
    stages, :func:`pinnpce.config.applicable_stages`): every case it draws is configured and
    runs the stages drawn, a ``single_xi`` figure draws no case of ``multi_xi`` (the cases
    with M > 1, :func:`pinnpce.config.multi_xi_cases`) and a ``multi_xi`` figure only those."""
    spec = FIGURE_SPECS[name]
    for case, stage in spec.needs:
        stages = case_stages.get(case)
        if stages is None or stage not in stages:
            return False
        if spec.single_xi and case in multi_xi:
            return False
        if spec.multi_xi and case not in multi_xi:
            return False
    return True


def run(case: str | None, params: dict[str, Any], inputs: dict[str, Path],
        outputs: dict[str, Path], threads: int = 1, log: Path | None = None
        ) -> dict[str, float]:
    """Draw ``params["figure"]`` into ``outputs["pdf"]`` and ``outputs["png"]``; no metrics."""
    name = params.get("figure")
    if name not in FIGURE_SPECS:
        raise ValueError(f"figures stage: params['figure'] = {name!r} is not a figure; known: "
                         f"{', '.join(FIGURE_SPECS)}")
    missing = [key for key in ("pdf", "png") if key not in outputs]
    if missing:
        raise ValueError(f"figures stage: outputs lack {missing} (give --output pdf=... "
                         "--output png=...)")
    context = FigureContext(name=str(name), params=params,
                            inputs={k: Path(v) for k, v in inputs.items()},
                            outputs=[Path(outputs["pdf"]), Path(outputs["png"])])
    written = FIGURE_SPECS[str(name)].draw(context)
    LOGGER.info("figure %s: wrote %s", name, ", ".join(map(str, written)))
    return {}

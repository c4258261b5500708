"""Stage kinds selected by name, and the static dispatch that calls them from the loop.

A kind is one module with ``Config, Params, State, build, init_state, step`` (see
:mod:`octoftc.sim.contracts`) plus one line here (:data:`CONTROLLERS`, :data:`FDI_KINDS`,
:data:`ALLOCATORS`). The loop calls :func:`controller_step` and friends; which kernel runs is
decided from the *type* of the Params record, at compile time:

- compiled, a ``numba.extending.overload`` looks the Params class up and returns that
  kind's kernel, so there is no run-time branch and every kernel stays in Numba's disk cache
  (first-class functions and closure factories are not cached across processes: numba#2956);
- with ``NUMBA_DISABLE_JIT=1`` the Python bodies below look the class up and call the same
  functions.

Measurements and the reasons for this choice: docs/architecture.md.
"""

from __future__ import annotations

import importlib

from numba.extending import overload

from ..errors import ConfigError

#: name -> module path, per stage. A new kind: one module, one line.
CONTROLLERS = {
    "smc": "octoftc.control.smc",
    "px4": "octoftc.control.px4",
    "indi": "octoftc.control.indi",
    "rates": "octoftc.control.rates",
    "primary-axis": "octoftc.control.primary_axis",
    "auto": "octoftc.control.auto",
}
FDI_KINDS = {
    "oracle": "octoftc.estimation.oracle",
    "kalman": "octoftc.estimation.kalman",
    "smo": "octoftc.estimation.smo",
    "thrust-balance": "octoftc.estimation.thrust_balance",
}
ALLOCATORS = {
    "joint": "octoftc.allocation.pinv:joint",
    "blocks": "octoftc.allocation.pinv:blocks",
    "seqdesat": "octoftc.allocation.seqdesat",
    "wls": "octoftc.allocation.wls",
    "trim-subset": "octoftc.allocation.trim_subset",
}
#: The estimator stage (issue 22; octoftc.sensors.estimator): what the controller takes for the state.
ESTIMATORS = {
    "ideal": "octoftc.sensors.estimator:ideal",
    "complementary": "octoftc.sensors.estimator:complementary",
}
STAGES = {"controller": CONTROLLERS, "fdi": FDI_KINDS, "allocation": ALLOCATORS, "estimator": ESTIMATORS}

_BY_PARAMS: dict[type, object] = {}  # Params class -> module (filled as kinds are loaded)

#: The tables as shipped: what :func:`added_kinds` tells a kind added at run time apart from.
_SHIPPED = {stage: dict(table) for stage, table in STAGES.items()}


def added_kinds() -> dict[str, dict[str, str]]:
    """The kinds added to the tables at run time (a plug-in's, a test's throwaway kind; or a shipped
    name pointed at another module): ``{stage: {kind: module path}}``, stages without any left out.
    A sweep's worker processes start from the shipped tables; the executors hand them these
    (:func:`add_kinds`), so that a kind registered in the parent flies in the workers too."""
    out = {}
    for stage, table in STAGES.items():
        extra = {k: v for k, v in table.items() if _SHIPPED[stage].get(k) != v}
        if extra:
            out[stage] = extra
    return out


def add_kinds(kinds: dict[str, dict[str, str]]) -> None:
    """Register ``{stage: {kind: module path}}`` (as :func:`added_kinds` returns) in the tables."""
    for stage, table in kinds.items():
        if stage not in STAGES:
            raise ConfigError(f"unknown stage {stage!r}; known stages: {', '.join(STAGES)}", field="stage",
                              value=stage)
        STAGES[stage].update(table)


def kind_module(stage: str, kind: str):
    """The module of ``kind`` for ``stage`` ('controller', 'fdi' or 'allocation')."""
    table = STAGES[stage]
    if kind not in table:
        raise ConfigError(f"field '{stage}.kind' = {kind!r}: unknown {stage} kind; known kinds: "
                          f"{', '.join(sorted(table))}", field=f"{stage}.kind", value=kind)
    path = table[kind].split(":")[0]
    mod = importlib.import_module(path)
    _BY_PARAMS[mod.Params] = mod
    return mod


#: What a controller's ``out.diag[0:2]`` and ``out.diag[2:5]`` are, when its module declares no
#: ``DIAG_NAMES`` (their maxima are the metrics ``inner_s_max`` and ``outer_s_max``).
DIAG_NAMES_DEFAULT = (("diag[0:2]", ""), ("diag[2:5]", ""))


def diag_names(kind: str) -> tuple:
    """((name, unit), (name, unit)) of controller ``kind``'s two diagnostics (``DIAG_NAMES`` of its
    module): what the metrics ``inner_s_max`` and ``outer_s_max`` measure for that kind."""
    return getattr(kind_module("controller", kind), "DIAG_NAMES", DIAG_NAMES_DEFAULT)


def default_allocation(controller_kind: str) -> str | None:
    """The allocator kind a controller kind pairs with when a scenario names none (hook
    ``DEFAULT_ALLOCATION`` of its module; None: the scenario default, ``joint``). Unknown kinds: None
    (the controller table's own check names them)."""
    if controller_kind not in CONTROLLERS:
        return None
    return getattr(kind_module("controller", controller_kind), "DEFAULT_ALLOCATION", None)


def kind_config_class(stage: str, kind: str):
    """The pydantic Config of a kind (modules with several kinds name theirs ``<Kind>Config``)."""
    mod = kind_module(stage, kind)
    spec = STAGES[stage][kind]
    if ":" in spec:
        return getattr(mod, spec.split(":")[1].title().replace("-", "") + "Config")
    return mod.Config


def parse_stage(stage: str, data) -> object:
    """Validate one stage table (a dict with ``kind``, or a Config) into its kind's Config."""
    from pydantic import BaseModel, ValidationError

    from ..errors import format_pydantic_error

    if isinstance(data, BaseModel):
        if type(data) is kind_config_class(stage, data.kind):
            return data
        data = data.model_dump()
    if not isinstance(data, dict):
        raise ConfigError(f"field '{stage}' = {data!r}: must be a table", field=stage, value=data)
    default = {"controller": "smc", "fdi": "oracle", "allocation": "joint", "estimator": "ideal"}[stage]
    kind = data.get("kind", default)
    if not isinstance(kind, str):
        raise ConfigError(f"field '{stage}.kind' = {kind!r}: must be a string; known kinds: "
                          f"{', '.join(sorted(STAGES[stage]))}", field=f"{stage}.kind", value=kind)
    cls = kind_config_class(stage, kind)
    try:
        return cls.model_validate({**data, "kind": kind})
    except ValidationError as exc:
        msg = format_pydantic_error(f"[{stage}] table (kind '{kind}')", exc).replace("field '", f"field '{stage}.")
        errs = exc.errors()
        field = f"{stage}." + ".".join(str(p) for p in errs[0]["loc"]) if errs else stage
        raise ConfigError(msg, field=field, value=errs[0].get("input") if errs else None) from None


def _module_of(params):
    return _BY_PARAMS[type(params)]


def _module_of_type(params_type):
    return _BY_PARAMS[params_type.instance_class]


# -- the stage calls (Python bodies run with the JIT disabled; overloads when compiled) --------

def controller_step(params, state, t, dt, meas, ref, report, out):
    return _module_of(params).step(params, state, t, dt, meas, ref, report, out)


def fdi_step(params, state, t, dt, meas, u_cmd, report):
    return _module_of(params).step(params, state, t, dt, meas, u_cmd, report)


def allocator_step(params, state, report, cout, u_max, u_out, clip_count):
    return _module_of(params).step(params, state, report, cout, u_max, u_out, clip_count)


@overload(controller_step, inline='always')
def _ol_controller_step(params, state, t, dt, meas, ref, report, out):
    fn = _module_of_type(params).step
    return lambda params, state, t, dt, meas, ref, report, out: fn(params, state, t, dt, meas, ref, report, out)


@overload(fdi_step, inline='always')
def _ol_fdi_step(params, state, t, dt, meas, u_cmd, report):
    fn = _module_of_type(params).step
    return lambda params, state, t, dt, meas, u_cmd, report: fn(params, state, t, dt, meas, u_cmd, report)


@overload(allocator_step, inline='always')
def _ol_allocator_step(params, state, report, cout, u_max, u_out, clip_count):
    fn = _module_of_type(params).step
    return lambda params, state, report, cout, u_max, u_out, clip_count: fn(params, state, report, cout, u_max,
                                                                             u_out, clip_count)

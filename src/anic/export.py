"""``anic export``: the real-time controller's sample as C99 a robot's loop can call.

:func:`export_c` writes, for any scenario (preset, TOML, own arm) and any registered controller
kind, the sample :class:`anic.RealtimeController` runs (:mod:`anic.rtstep`: reference, observer,
controller, drive limit, health rule) as C generated from the same jaxpr by :mod:`anic.codegen` —
not a second, hand-written controller. The scenario's constants (gains, the nominal model, the
networks' centres, the reference) are compiled in as ``static const`` tables; the caller owns a
state struct and a work struct; nothing is allocated, no thread is started, no global is written,
and only C99's ``<math.h>`` is called. The directory also gets a C++ wrapper in ros2_control's
lifecycle shape, a Makefile, a benchmark program and a README (docs/realtime.md).

:class:`CBackend` is the same C compiled into a shared object and called through ctypes: it is
``RealtimeController(..., backend="c")``.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ._setup import configure
from ._version import __version__
from .codegen.cbuild import CFLAGS, compile_shared, load
from .codegen.emit import emit_function, emit_source
from .engine import Model
from .errors import ArgumentError
from .metrics import Failure
from .rtstep import MONITOR_FIELDS, Monitor, Sample, sample_function
from .scenario.build import build
from .scenario.resolve import resolve, to_toml

__all__ = ["CBackend", "CProgram", "c_program", "export_c"]


@dataclass
class CProgram:
    """The generated C of one model's sample: ``header`` (P.h), ``source`` (P.c) and the sizes a
    caller needs (``n`` joints, ``d`` task coordinates, ``nx`` state, the work struct's arrays)."""

    prefix: str
    header: str
    source: str
    n: int
    d: int
    nx: int
    n_double: int
    n_int: int
    info: list  # (name, size, offset, shape) of each info entry
    measured_current: bool
    primitives: dict

    @property
    def n_info(self) -> int:
        return sum(size for _, size, _, _ in self.info)

    def translation_unit(self) -> str:
        """P.c with P.h pasted in: one source, for a shared object."""
        return self.source.replace(f'#include "{self.prefix}.h"\n', self.header + "\n", 1)


#: words a prefix cannot be: C and C++ keywords (the C++ wrapper's namespace is the prefix)
_KEYWORDS = set(
    "alignas alignof and and_eq asm auto bitand bitor bool break case catch char class compl const constexpr const_cast continue "
    "decltype default delete do double dynamic_cast else enum explicit export extern false float for friend goto if inline int "
    "long mutable namespace new noexcept not not_eq nullptr operator or or_eq private protected public register "
    "reinterpret_cast restrict return short signed sizeof static static_assert static_cast struct switch template this "
    "thread_local throw true try typedef typeid typename union unsigned using virtual void volatile wchar_t while xor xor_eq".split()
)


def _check_prefix(prefix: str) -> str:
    if not prefix.isidentifier() or not prefix.isascii() or prefix.startswith("_"):
        raise ArgumentError("prefix", f"must be a C identifier (letters, digits, _; not starting with a digit or _), got {prefix!r}")
    if prefix in _KEYWORDS:
        raise ArgumentError("prefix", f"{prefix!r} is a C or C++ keyword; choose another name, e.g. {prefix}_arm")
    return prefix


def _doubles(values) -> str:
    return ", ".join(float(v).hex() for v in np.asarray(values, np.float64).reshape(-1))


def c_program(m: Model, prefix: str = "anic", scenario: str = "") -> CProgram:
    """The C of model ``m``'s real-time sample (module docstring), functions named ``prefix_*``."""
    p = _check_prefix(prefix)
    P = p.upper()
    configure()
    sample: Sample = sample_function(m)
    args = sample.example_args()
    core = emit_function(sample.step, *args, name=f"{p}_sample")
    init = emit_function(sample.init, np.asarray(m.q0, np.float64), name=f"{p}_init_x")
    out_shapes = jax.eval_shape(sample.step, *args)
    info, off = [], 0
    for name, leaf in zip(sample.info_keys, out_shapes[5]):
        size = int(np.prod(leaf.shape, dtype=np.int64))
        info.append((name, size, off, tuple(leaf.shape)))
        off += size
    n, d, nx = sample.n, sample.d, int(np.size(sample.x0))
    n_double, n_int = max(core.n_double, init.n_double, 1), max(core.n_int, init.n_int, 1)
    n_info = max(off, 1)
    limit = float(m.actuator.limit_voltage) if m.actuator.limit_voltage is not None else 0.0
    NM = len(Monitor._fields)
    MONITOR_DOC = ", ".join(MONITOR_FIELDS.values())
    failures = ", ".join(f"{P}_{'HEALTHY' if f == Failure.NONE else f.name} = {int(f)}" for f in Failure)
    mon_args = ", ".join("s->mon" if j == 0 else f"s->mon + {j}" for j in range(NM))
    header = f"""/* {p}.h: the real-time sample of anic {__version__} (scenario {scenario or "given as a model"}),
 * generated by `anic export` from the JAX step anic.RealtimeController runs. Do not edit: regenerate.
 * C99, float64, no heap, no threads, no mutable globals. See README.md beside it and anic's docs/realtime.md. */
#ifndef {P}_H
#define {P}_H
#include <stdint.h>
#ifdef __cplusplus
extern "C" {{
#endif

#define {P}_N {n} /* joints: q [rad], u [V], current [A] */
#define {P}_D {d} /* task coordinates: F_e [N] */
#define {P}_NX {nx} /* the packed observer + controller state */
#define {P}_DT {float(m.dt)!r} /* sample period [s] */
#define {P}_MEASURED_CURRENT {int(bool(m.measured_current))} /* 1: {p}_step needs the measured armature currents */
#define {P}_VOLTAGE_LIMIT {limit!r} /* the drive's limit [V]; 0: none */
#define {P}_INFO_COUNT {len(info)}
enum {{ {failures} }}; /* anic.metrics.Failure */

typedef struct {p}_state {{
  double x[{P}_NX]; /* observer and controller states */
  double mon[{NM}]; /* the health monitor (anic.rtstep.Monitor): {MONITOR_DOC} */
  int64_t failed; /* 1 from the first sample that broke the health rule */
  int64_t k; /* samples since {p}_init */
  int64_t failure; /* the rule broken first ({P}_HEALTHY while healthy) */
  int64_t failed_at; /* the sample it broke at, -1 while healthy */
}} {p}_state;

typedef struct {p}_work {{
  double d[{n_double}]; /* scratch */
  int64_t i[{n_int}]; /* scratch */
  double info[{n_info}]; /* what the last sample used: {p}_info */
}} {p}_work;

/* sample 0 at joint positions q0 [rad] ({P}_N values; NULL: the scenario's initial pose) */
void {p}_init({p}_state *s, {p}_work *w, const double *q0);
/* one sample: q [rad] ({P}_N), F_e [N] along the task axes ({P}_D), current [A] ({P}_N, or NULL when
 * {P}_MEASURED_CURRENT is 0) in; u [V] ({P}_N) out. Returns s->failure: once it is not {P}_HEALTHY, u = 0
 * and the state is held until {p}_init. Allocates nothing. */
int {p}_step({p}_state *s, {p}_work *w, const double *q, const double *F_e, const double *current, double *u);
/* the names of the info entries, and the values of entry `index` of the last sample (*size of them) */
extern const char *const {p}_info_names[{P}_INFO_COUNT];
const double *{p}_info(const {p}_work *w, int index, int *size);

#ifdef __cplusplus
}}
#endif
#endif
"""
    names = ", ".join(f'"{name}"' for name, *_ in info)
    info_args = ", ".join(f"w->info + {o}" for _, _, o, _ in info)
    body = emit_source([core, init], header=f'#include "{p}.h"')
    body = body.replace(f"void {p}_sample(", f"static void {p}_sample(").replace(f"void {p}_init_x(", f"static void {p}_init_x(")
    source = f"""/* {p}.c: generated by `anic export` (anic {__version__}) from the JAX step; do not edit. */
{body}
static const double {p}_q0[{P}_N] = {{ {_doubles(m.q0)} }};
static const double {p}_zero[{P}_N] = {{ 0.0 }};
static const int {p}_info_offset[{P}_INFO_COUNT] = {{ {", ".join(str(o) for _, _, o, _ in info)} }};
static const int {p}_info_size[{P}_INFO_COUNT] = {{ {", ".join(str(s_) for _, s_, _, _ in info)} }};
const char *const {p}_info_names[{P}_INFO_COUNT] = {{ {names} }};

void {p}_init({p}_state *s, {p}_work *w, const double *q0) {{
  {p}_init_x(q0 ? q0 : {p}_q0, s->x, w->d, w->i);
  for (int j = 0; j < {NM}; j++) s->mon[j] = 0.0;
  s->failed = 0;
  s->k = 0;
  s->failure = {P}_HEALTHY;
  s->failed_at = -1;
  for (int j = 0; j < {n_info}; j++) w->info[j] = 0.0;
}}

int {p}_step({p}_state *s, {p}_work *w, const double *q, const double *F_e, const double *current, double *u) {{
  int64_t failed = s->failed, bad = 0, why = 0;
  {p}_sample(s->x, {mon_args}, &failed, &s->k, q, F_e, current ? current : {p}_zero,
      s->x, {mon_args}, u, &bad, &why, {info_args}, w->d, w->i);
  if (bad && !s->failed) {{
    s->failure = why;
    s->failed_at = s->k;
  }}
  s->failed = bad;
  s->k += 1;
  return (int)s->failure;
}}

const double *{p}_info(const {p}_work *w, int index, int *size) {{
  if (index < 0 || index >= {P}_INFO_COUNT) {{
    if (size) *size = 0;
    return 0;
  }}
  if (size) *size = {p}_info_size[index];
  return w->info + {p}_info_offset[index];
}}
"""
    counts: dict[str, int] = {}
    for f in (core, init):
        for k, v in f.primitives.items():
            counts[k] = counts.get(k, 0) + v
    return CProgram(p, header, source, n, d, nx, n_double, n_int, info, bool(m.measured_current), counts)


# ------------------------------------------------------------------------------------ the files


def _template(name: str) -> str | None:
    try:
        return (resources.files("anic") / "codegen" / "templates" / name).read_text()
    except (FileNotFoundError, OSError):
        return None


def _bench_c(p: str) -> str:
    P = p.upper()
    return f"""/* bench.c: the latency of {p}_step, generated by `anic export`.
 * ./bench [calls] [seconds-per-episode]: p50 / p99 / p99.9 / max over `calls` calls (default 10^6), the arm held at
 * the scenario's pose with no contact force (the controller works on a real transient), a new episode ({p}_init,
 * untimed) every `seconds-per-episode` (default 20 s of samples). Built with -DCOUNT_HEAP (make bench-count) it also
 * counts the calls of malloc, calloc, realloc and free made while timing (GNU ld's --wrap). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{p}.h"

#ifdef COUNT_HEAP
#include <stddef.h>
static long heap_calls = 0;
void *__real_malloc(size_t n); void *__real_calloc(size_t a, size_t b); void *__real_realloc(void *q, size_t n); void __real_free(void *q);
void *__wrap_malloc(size_t n) {{ heap_calls++; return __real_malloc(n); }}
void *__wrap_calloc(size_t a, size_t b) {{ heap_calls++; return __real_calloc(a, b); }}
void *__wrap_realloc(void *q, size_t n) {{ heap_calls++; return __real_realloc(q, n); }}
void __wrap_free(void *q) {{ heap_calls++; __real_free(q); }}
#endif

static {p}_state state;
static {p}_work work;

static int cmp(const void *a, const void *b) {{
  long long x = *(const long long *)a, y = *(const long long *)b;
  return (x > y) - (x < y);
}}

static long long now_ns(void) {{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}}

int main(int argc, char **argv) {{
  long calls = argc > 1 ? atol(argv[1]) : 1000000L;
  double episode_s = argc > 2 ? atof(argv[2]) : 20.0;
  long episode = (long)(episode_s / {P}_DT + 0.5);
  if (calls < 1 || episode < 1) {{ fprintf(stderr, "usage: bench [calls >= 1] [seconds-per-episode > 0]\\n"); return 2; }}
  long long *lat = (long long *)malloc((size_t)calls * sizeof(long long));
  if (!lat) {{ fprintf(stderr, "bench: cannot hold %ld latencies\\n", calls); return 2; }}
  double q[{P}_N], F[{P}_D] = {{0}}, cur[{P}_N] = {{0}}, u[{P}_N];
  {p}_init(&state, &work, NULL);
  int size = 0;
  (void)size;
  /* the scenario's pose: x[0..N-1] is the observer's position estimate, initialised to q0 */
  for (int j = 0; j < {P}_N; j++) q[j] = state.x[j];
  for (int j = 0; j < 1000; j++) {p}_step(&state, &work, q, F, {P}_MEASURED_CURRENT ? cur : NULL, u);
  {p}_init(&state, &work, NULL);
  long unhealthy = 0;
  double checksum = 0.0;
#ifdef COUNT_HEAP
  heap_calls = 0;
#endif
  for (long c = 0; c < calls; c++) {{
    if (c > 0 && c % episode == 0) {{
#ifdef COUNT_HEAP
      long h = heap_calls;
#endif
      {p}_init(&state, &work, NULL);
#ifdef COUNT_HEAP
      heap_calls = h;
#endif
    }}
    long long t0 = now_ns();
    int f = {p}_step(&state, &work, q, F, {P}_MEASURED_CURRENT ? cur : NULL, u);
    lat[c] = now_ns() - t0;
    unhealthy += f != {P}_HEALTHY;
    checksum += u[0];
  }}
#ifdef COUNT_HEAP
  long heap = heap_calls;
#endif
  qsort(lat, (size_t)calls, sizeof(long long), cmp);
  double us = 1e-3;
  printf("calls %ld\\n", calls);
  printf("p50_us %.3f\\np99_us %.3f\\np99.9_us %.3f\\nmax_us %.3f\\n", lat[calls / 2] * us, lat[(long)(calls * 0.99)] * us,
         lat[(long)(calls * 0.999)] * us, lat[calls - 1] * us);
  printf("unhealthy_calls %ld\\n", unhealthy);
  printf("checksum %.17g\\n", checksum);
#ifdef COUNT_HEAP
  printf("heap_calls %ld\\n", heap);
#endif
  free(lat);
  return 0;
}}
"""


def _makefile(p: str) -> str:
    flags = " ".join(f for f in CFLAGS)
    return f"""# generated by `anic export`: make (the object, a static library, the benchmark), make bench-count (GNU ld:
# the benchmark counting heap calls), make check-symbols (the object references no heap or thread function)
CC ?= cc
CXX ?= c++
CFLAGS ?= {flags}
LDLIBS = -lm

all: lib{p}.a bench

{p}.o: {p}.c {p}.h
\t$(CC) $(CFLAGS) -c {p}.c -o $@

lib{p}.a: {p}.o
\tar rcs $@ $^

bench: bench.c {p}.o
\t$(CC) $(CFLAGS) bench.c {p}.o -o $@ $(LDLIBS)

bench-count: bench.c {p}.o
\t$(CC) $(CFLAGS) -DCOUNT_HEAP bench.c {p}.o -o $@ -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free $(LDLIBS)

check-symbols: {p}.o
\t@! nm -u {p}.o | grep -E ' (malloc|calloc|realloc|free|pthread_[a-z_]*)$$' && echo "{p}.o: no heap or thread symbol"

clean:
\trm -f {p}.o lib{p}.a bench bench-count

.PHONY: all clean check-symbols
"""


def _readme(prog: CProgram, scenario: str) -> str:
    p, P = prog.prefix, prog.prefix.upper()
    rows = "\n".join(f"| {i} | `{name}` | {size} |" for i, (name, size, _, _) in enumerate(prog.info))
    return f"""# {p}: anic's real-time controller for `{scenario}`, in C

Generated by `anic export` (anic {__version__}) from the JAX step `anic.RealtimeController` runs — not
a port: regenerate it after changing the scenario, never edit it. C99, float64; the caller owns
`{p}_state` ({8 * (prog.nx + 7)} bytes) and `{p}_work` ({8 * (prog.n_double + prog.n_int + max(prog.n_info, 1))} bytes); no heap,
no threads, no mutable globals, nothing beyond C99's `<math.h>`.

```c
#include "{p}.h"
static {p}_state s;  static {p}_work w;          /* or members of your controller */
{p}_init(&s, &w, NULL);                            /* NULL: the scenario's initial pose */
/* every {P}_DT s: */
int failure = {p}_step(&s, &w, q, F_e, NULL, u);   /* q [rad] x {prog.n}, F_e [N] x {prog.d} in; u [V] x {prog.n} out */
```

{P}_N = {prog.n} joints, {P}_D = {prog.d} task coordinates; {"the controller needs the measured armature currents (pass `current`)" if prog.measured_current else "pass `current` = NULL (the observer estimates the currents)"}.
`failure` is 0 while healthy; from the first sample that breaks the health rule (1 diverged, 2 an
implausible voltage, 3 the force lost) `u` is 0 and the state is held until `{p}_init`.

Files: `{p}.h`, `{p}.c` (the controller), `{p}.hpp` (a header-only C++ wrapper in ros2_control's
lifecycle shape), `bench.c` (latency), `Makefile`.

```bash
make                 # {p}.o, lib{p}.a, bench
./bench 1000000      # p50 / p99 / p99.9 / max of {p}_step [us]
make bench-count && ./bench-count 100000   # ... and the heap calls while timing (GNU ld): 0
make check-symbols   # {p}.o references no malloc/calloc/realloc/free/pthread symbol
```

What `{p}_info(&w, index, &size)` returns after a step:

| index | name | values |
|---:|---|---:|
{rows}

The generator: anic's `codegen/emit.py` walks the jaxpr of the sample and writes one C statement or
loop per operation ({sum(prog.primitives.values())} operations here). The C agrees with the JAX step to
rounding (a sum's order, a transcendental's polynomial; see anic's docs/realtime.md for the measured
difference).
"""


def export_c(
    source: str | Path | dict | Model = "case1",
    out_dir: str | Path = "anic_c",
    prefix: str = "anic",
    overrides: dict[str, Any] | None = None,
    variant: str | None = None,
) -> Path:
    """Write the C of ``source``'s real-time sample into ``out_dir`` (module docstring); returns the
    directory. ``source``: a preset name, a TOML path, a resolved scenario or a built model;
    ``overrides`` and ``variant`` as for :func:`anic.resolve`; ``prefix`` names the files and the C
    functions (``prefix.h``, ``prefix_step``)."""
    _check_prefix(prefix)
    configure()
    cfg = None
    if isinstance(source, Model):
        m, name = source, "a built model"
    else:
        cfg = source if isinstance(source, dict) else resolve(source, overrides, variant)
        m, name = build(cfg), str(source) if not isinstance(source, dict) else "a resolved scenario"
    prog = c_program(m, prefix, scenario=name)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ArgumentError("--out", f"{str(out)!r} is a file; give a directory")
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{prefix}.h").write_text(prog.header)
    (out / f"{prefix}.c").write_text(prog.source)
    (out / "bench.c").write_text(_bench_c(prefix))
    (out / "Makefile").write_text(_makefile(prefix))
    (out / "README.md").write_text(_readme(prog, name))
    if cfg is not None:  # what was compiled in, to rebuild it
        (out / "scenario.toml").write_text(to_toml(cfg, version=__version__))
    hpp = _template("controller.hpp")
    if hpp is not None:
        (out / f"{prefix}.hpp").write_text(hpp.replace("@PU@", prefix.upper()).replace("@P@", prefix))
    return out


# --------------------------------------------------------------------------------- the backend


class CBackend:
    """:class:`anic.RealtimeController`'s ``backend="c"``: the model's :func:`c_program` compiled
    into a shared object (cached by content, :mod:`anic.codegen.cbuild`) and called through ctypes,
    the state and work structs held in numpy buffers."""

    def __init__(self, m: Model, sample: Sample | None = None, prefix: str = "anic"):
        self.prog = prog = c_program(m, prefix)
        self.lib = load(compile_shared(prog.translation_unit(), name=prefix))
        nx = prog.nx
        nm = len(Monitor._fields)
        self._state = np.zeros(nx + nm + 4)  # x, mon[nm], failed, k, failure, failed_at (8-byte fields)
        self._ints = self._state[nx + nm :].view(np.int64)
        self._work = np.zeros(prog.n_double + prog.n_int + max(prog.n_info, 1))
        self._info_view = self._work[prog.n_double + prog.n_int :]
        self._q, self._F, self._cur, self._u = np.zeros(prog.n), np.zeros(prog.d), np.zeros(prog.n), np.zeros(prog.n)
        vp = ctypes.c_void_p
        self._init = getattr(self.lib, f"{prefix}_init")
        self._init.argtypes, self._init.restype = [vp, vp, vp], None
        self._step = getattr(self.lib, f"{prefix}_step")
        self._step.argtypes, self._step.restype = [vp] * 6, ctypes.c_int
        self._ptrs = [a.ctypes.data for a in (self._state, self._work, self._q, self._F, self._cur, self._u)]

    def reset(self, q0) -> None:
        self._q[:] = q0
        self._init(self._ptrs[0], self._ptrs[1], self._ptrs[2])

    def step(self, q, F, cur):
        self._q[:] = q
        self._F[:] = F
        self._cur[:] = cur
        why = self._step(*self._ptrs)
        return self._u.copy(), bool(self._ints[0]), int(why)

    @property
    def x(self) -> np.ndarray:
        return self._state[: self.prog.nx].copy()

    def info(self) -> tuple:
        return tuple(self._info_view[o : o + s].reshape(shape).copy() for _, s, o, shape in self.prog.info)

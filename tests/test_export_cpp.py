"""anic export's C++ wrapper: P.hpp over the generated P.h / P.c (docs/realtime.md).

The exported Case 1 controller is built as a real-time caller builds it (``cc -std=c99`` for the C
step, ``g++ -std=c++17`` for a program that uses only the wrapper), stepped 2000 samples at a held
pose with no contact force, and compared with :class:`anic.RealtimeController` fed the same inputs.
"""

from __future__ import annotations

import importlib.resources
import shutil
import subprocess

import numpy as np
import pytest

import anic

CXX = shutil.which("g++")
CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(
    CXX is None or CC is None, reason="g++ and a C compiler (cc) on PATH are needed to build the exported controller"
)

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
CXXFLAGS = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
STEPS = 2000  # samples: 2 s at 1 ms, past the first second after which the voltage rule judges
PRINT_EVERY = 250  # the program prints u at k = 0, 250, ... and at the last sample
RTOL = 1e-9  # of max |u| over the printed samples: the same float64 arithmetic, in another order
INFO_COMPARED = ("X_r", "dX_r", "F_d", "F_ref", "contact")

# Uses the wrapper only (never arm.h's functions): configure, activate at the scenario's pose
# (on_activate(nullptr) -> arm_init(..., NULL)), hold q from argv with F_e = 0.
PROGRAM = r"""
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "arm.hpp"

using C = anic_gen::arm::Controller;

static void print(const char* tag, const double* v, std::size_t size) {
  std::printf("%s", tag);
  for (std::size_t i = 0; i < size; ++i) std::printf(" %.17g", v[i]);
  std::printf("\n");
}

int main(int argc, char** argv) {
  if (argc != 1 + static_cast<int>(C::n)) return 2;
  C::Joints q{}, u{}, current{};  // current: zeros, read only when C::measured_current
  C::Task F{};
  for (std::size_t j = 0; j < C::n; ++j) q[j] = std::strtod(argv[1 + j], nullptr);

  C c;
  u.fill(1.0);
  std::printf("unconfigured_rc %d\n", c.update(q, F, current, u));
  print("unconfigured_u", u.data(), C::n);
  if (!c.on_configure()) return 3;
  u.fill(1.0);
  std::printf("inactive_rc %d\n", c.update(q, F, current, u));
  print("inactive_u", u.data(), C::n);
  if (!c.on_activate(nullptr)) return 4;

  C::Joints bad = q;  // a refused sample: u = 0 V, the state does not advance
  bad[0] = std::nan("");
  u.fill(1.0);
  std::printf("nonfinite_rc %d\n", c.update(bad, F, current, u));
  print("nonfinite_u", u.data(), C::n);
  std::printf("nonfinite_sample %lld\n", static_cast<long long>(c.sample()));

  const int steps = STEPS;
  int rc = 0;
  for (int k = 0; k < steps; ++k) {
    rc = c.update(q, F, C::measured_current ? current.data() : nullptr, u);
    if (k % PRINT_EVERY == 0 || k == steps - 1) {
      std::printf("step_%d", k);
      print("", u.data(), C::n);
    }
  }
  std::printf("rc %d\nfailure %d\nhealthy %d\nsample %lld\n", rc, c.failure(), c.healthy() ? 1 : 0,
              static_cast<long long>(c.sample()));
  for (int i = 0; i < C::info_count; ++i) {
    anic_gen::arm::Info v = c.info(i);
    std::printf("info_%s", C::info_name(i));
    print("", v.data, v.size);
  }
  std::printf("bad_info %d\n", (c.info(-1).empty() && c.info(C::info_count).empty()) ? 1 : 0);

  c.on_deactivate(u);
  print("deactivated_u", u.data(), C::n);
  u.fill(1.0);
  std::printf("after_deactivate_rc %d\n", c.update(q, F, current, u));
  print("after_deactivate_u", u.data(), C::n);
  return 0;
}
""".replace("STEPS", str(STEPS)).replace("PRINT_EVERY", str(PRINT_EVERY))


def _run(cmd, cwd, timeout=300):
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} exited with {r.returncode}:\n{r.stdout}\n{r.stderr}"
    return r.stdout


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The exported directory, the program's output parsed (tag -> values) and the reference controller."""
    out = anic.export_c("case1", tmp_path_factory.mktemp("export"), prefix="arm")
    for name in ("arm.h", "arm.c", "arm.hpp"):
        assert (out / name).is_file(), f"export_c wrote no {name} into {out}"
    (out / "main.cpp").write_text(PROGRAM)
    _run([CC, *CFLAGS, "-c", "arm.c", "-o", "arm.o"], out)
    _run([CXX, *CXXFLAGS, "main.cpp", "arm.o", "-o", "main", "-lm"], out)

    ctrl = anic.RealtimeController("case1")
    q0 = np.asarray(ctrl.model.q0, dtype=np.float64)
    text = _run([str(out / "main"), *(f"{v:.17g}" for v in q0)], out, timeout=60)
    lines = {}
    for line in text.splitlines():
        tag, *values = line.split()
        lines[tag] = np.array([float(v) for v in values])
    return out, lines, ctrl, q0


def test_the_exported_header_is_the_template_with_the_prefix(exported):
    """P.hpp is the template with @P@ -> the prefix and @PU@ -> its upper case, and nothing else."""
    out, *_ = exported
    template = (importlib.resources.files("anic") / "codegen" / "templates" / "controller.hpp").read_text()
    assert (out / "arm.hpp").read_text() == template.replace("@PU@", "ARM").replace("@P@", "arm")


def test_the_cpp_controller_gives_the_realtime_controllers_voltages(exported):
    """2000 samples through the wrapper: u equals RealtimeController's to 1e-9 of max |u|, the same
    failure code, and the info of the last sample."""
    _, lines, ctrl, q0 = exported
    ctrl.reset()  # the scenario's pose, as arm_init(..., NULL)
    zeros_d = np.zeros(ctrl.d)
    current = np.zeros(ctrl.n) if ctrl.model.measured_current else None
    ours, theirs = [], []
    for k in range(STEPS):
        u = ctrl.step(q0, zeros_d, current)
        if k % PRINT_EVERY == 0 or k == STEPS - 1:
            ours.append(lines[f"step_{k}"])
            theirs.append(np.array(u, dtype=np.float64))
    ours, theirs = np.array(ours), np.array(theirs)
    scale = np.abs(theirs).max()
    assert scale > 1.0, "the reference commanded (almost) nothing: the comparison would prove nothing"
    assert np.abs(ours - theirs).max() <= RTOL * scale, f"C++ {ours[-1]} against Python {theirs[-1]}"

    assert int(lines["rc"][0]) == int(ctrl.failure) == int(lines["failure"][0])
    assert bool(lines["healthy"][0]) == ctrl.healthy
    assert int(lines["sample"][0]) == STEPS == ctrl.k
    for name in INFO_COMPARED:
        got, want = lines[f"info_{name}"], np.ravel(ctrl.info[name]).astype(np.float64)
        assert got.shape == want.shape, f"info {name}: {got.shape} values, RealtimeController has {want.shape}"
        assert np.abs(got - want).max() <= RTOL * max(1.0, np.abs(want).max()), f"info {name}: {got} against {want}"
    assert lines["bad_info"][0] == 1


def test_an_inactive_controller_commands_zero_volts(exported):
    """Before on_configure, before on_activate and after on_deactivate update writes 0 V and returns
    kInactive (-1); a non-finite q is refused (0 V, kNonFinite = -3) without advancing the sample."""
    _, lines, ctrl, _ = exported
    for tag in ("unconfigured", "inactive", "after_deactivate"):
        assert int(lines[f"{tag}_rc"][0]) == -1, tag
        np.testing.assert_array_equal(lines[f"{tag}_u"], np.zeros(ctrl.n), err_msg=tag)
    np.testing.assert_array_equal(lines["deactivated_u"], np.zeros(ctrl.n))
    assert int(lines["nonfinite_rc"][0]) == -3
    np.testing.assert_array_equal(lines["nonfinite_u"], np.zeros(ctrl.n))
    assert int(lines["nonfinite_sample"][0]) == 0


def test_the_wrapper_builds_as_cpp20_without_exceptions(exported):
    """The same program under C++20 with -fno-exceptions -fno-rtti (a real-time build's flags)."""
    out, *_ = exported
    flags = [f if f != "-std=c++17" else "-std=c++20" for f in CXXFLAGS]
    _run([CXX, *flags, "-fno-exceptions", "-fno-rtti", "-fsyntax-only", "main.cpp"], out)

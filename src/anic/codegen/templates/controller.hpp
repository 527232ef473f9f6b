// @P@.hpp: header-only C++17 wrapper of the generated C controller step @P@.h / @P@.c.
//
// Written by `anic export SCENARIO --out DIR --prefix @P@` from anic's template
// src/anic/codegen/templates/controller.hpp (the exporter substitutes the prefix, nothing else).
// The C code is the observer + controller of the scenario, one sample per call, float64, no heap,
// no threads, no mutable globals; this header gives it the shape of a lifecycle controller:
//
//     anic_gen::@P@::Controller c;
//     c.on_configure();                 // allocates @P@_state and @P@_work (the only allocation)
//     c.on_activate();                  // @P@_init at the scenario's pose (or on_activate(q0))
//     int rc = c.update(q, F_e, u);     // every sample: q [rad], F_e [N] in, u [V] out; no allocation,
//                                       // no exception, no lock, no system call
//     c.on_deactivate(u);               // u = 0 V; update() returns 0 V until the next on_activate
//
// What update() returns: 0 healthy; > 0 the controller's failure (@PU@_DIVERGED, @PU@_VOLTAGE,
// @PU@_FORCE_LOST, @PU@_POSITION_LOST = anic.metrics.Failure), after which u = 0 V until on_activate; < 0 the wrapper
// refused the call (kInactive, kMissingCurrent, kNonFinite): u = 0 V and the state did not advance.
//
// Mapping to ros2_control (controller_interface::ControllerInterface). A sketch: not compiled
// against ROS 2, not run on an arm.
//   on_init / on_configure(State)  -> Controller::on_configure(); reserve the loaned interfaces here
//   command_interface_configuration -> n interfaces "<joint>/voltage" (armature voltages [V]; not one
//                                      of the standard position/velocity/effort names, so the
//                                      hardware interface of the voltage-driven joints must export it)
//   state_interface_configuration  -> n "<joint>/position" [rad], the force sensor's interfaces
//                                      (semantic_components::ForceTorqueSensor, "<sensor>/force.x" ...),
//                                      and n "<joint>/current" [A] when measured_current is true
//   on_activate(State)             -> Controller::on_activate(q0) with the joint positions read now
//                                      (or on_activate() for the scenario's pose)
//   update(time, period)           -> copy the state interfaces into std::array members, rotate the
//                                      sensor's force into the d task axes of the scenario, call
//                                      Controller::update, write u to the command interfaces;
//                                      return controller_interface::return_type::ERROR when rc != 0
//   on_deactivate(State)           -> Controller::on_deactivate(u), write the zeros, release interfaces
//   on_cleanup(State)              -> Controller::on_cleanup()
//
// Mapping to libfranka. A sketch, not run on a Franka. libfranka's torque callback returns
// franka::Torques (joint torques [N m], without gravity and friction), not armature voltages: this
// controller's u is not a valid franka::Torques. docs/realtime.md says what a torque-level arm needs.
// The callback's shape, for a drive that does take voltages behind the same kind of 1 kHz callback:
//   before robot.control(...): mlockall, Controller::on_configure(), on_activate(state.q)
//   in the callback: std::array q = state.q; F_e from the wrench estimate in the task axes;
//                    rc = update(q, F_e, u); on rc != 0 finish the motion (motion_finished = true)
//   after it returns or throws: on_deactivate(u)
//
// Real-time use: call on_configure() and on_activate() outside the loop; call update() from one
// thread only; the class is not thread-safe and not copyable (it owns its storage; it can be moved
// outside the loop).
#ifndef ANIC_GEN_@PU@_HPP
#define ANIC_GEN_@PU@_HPP

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>

extern "C" {
#include "@P@.h"
}

namespace anic_gen {
namespace @P@ {

/// The values of one info entry of the last step (span-like: pointer and size; empty if no such entry).
struct Info {
  const double* data = nullptr;
  std::size_t size = 0;

  const double* begin() const noexcept { return data; }
  const double* end() const noexcept { return data + size; }
  bool empty() const noexcept { return size == 0; }
  double operator[](std::size_t i) const noexcept { return data[i]; }
};

class Controller {
 public:
  using State = ::@P@_state;
  using Work = ::@P@_work;

  static constexpr std::size_t n = @PU@_N;    ///< joints: q, u, current have n entries
  static constexpr std::size_t d = @PU@_D;    ///< task coordinates: F_e has d entries
  static constexpr std::size_t nx = @PU@_NX;  ///< size of the packed observer + controller state
  static constexpr double dt = @PU@_DT;       ///< sample period [s]
  static constexpr bool measured_current = (@PU@_MEASURED_CURRENT) != 0;  ///< update needs the currents [A]
  static constexpr double voltage_limit = @PU@_VOLTAGE_LIMIT;            ///< the drive's limit [V], 0: none
  static constexpr int info_count = @PU@_INFO_COUNT;

  // what update() returns besides the generated failure codes (which are >= 0)
  static constexpr int kHealthy = @PU@_HEALTHY;
  static constexpr int kDiverged = @PU@_DIVERGED;
  static constexpr int kVoltage = @PU@_VOLTAGE;
  static constexpr int kForceLost = @PU@_FORCE_LOST;
  static constexpr int kPositionLost = @PU@_POSITION_LOST;
  static constexpr int kInactive = -1;        ///< not configured or not active: u = 0 V
  static constexpr int kMissingCurrent = -2;  ///< measured_current and current == nullptr: u = 0 V
  static constexpr int kNonFinite = -3;       ///< a NaN or infinite input: u = 0 V, sample refused

  using Joints = std::array<double, n>;
  using Task = std::array<double, d>;

  static_assert(n > 0 && d > 0 && nx > 0, "the generated header declares empty dimensions");
  static_assert(dt > 0.0, "the sample period must be positive");
  static_assert(std::is_trivially_copyable<State>::value && std::is_trivially_copyable<Work>::value,
                "the generated state and work must be plain C structs");

  Controller() noexcept = default;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;
  Controller(Controller&&) noexcept = default;
  Controller& operator=(Controller&&) noexcept = default;
  ~Controller() = default;

  /// Allocates and zero-fills @P@_state and @P@_work (the zero fill touches every page, so none
  /// faults later in update). The only allocation of the class; false if it failed. Inactive after it.
  bool on_configure() noexcept {
    active_ = false;
    initialized_ = false;
    if (!state_) state_.reset(new (std::nothrow) State());
    if (!work_) work_.reset(new (std::nothrow) Work());
    if (!state_ || !work_) {
      on_cleanup();
      return false;
    }
    std::memset(static_cast<void*>(state_.get()), 0, sizeof(State));
    std::memset(static_cast<void*>(work_.get()), 0, sizeof(Work));
    return true;
  }

  /// Starts at sample 0 (@P@_init): the observer at q0 [rad] (n values), or at the scenario's
  /// pose when q0 is nullptr. False if not configured or q0 is not finite.
  bool on_activate(const double* q0 = nullptr) noexcept {
    if (!configured()) return false;
    if (q0 != nullptr && !finite(q0, n)) return false;
    ::@P@_init(state_.get(), work_.get(), q0);
    initialized_ = true;
    active_ = true;
    return true;
  }
  bool on_activate(const Joints& q0) noexcept { return on_activate(q0.data()); }

  /// One sample: q [rad] (n), F_e [N] (d, the scenario's task axes), current [A] (n; read only when
  /// measured_current, else pass nullptr), u [V] (n) out. Returns the code described at the top.
  int update(const Joints& q, const Task& F_e, const double* current, Joints& u) noexcept {
    return update(q.data(), F_e.data(), current, u.data());
  }
  int update(const Joints& q, const Task& F_e, const Joints& current, Joints& u) noexcept {
    return update(q.data(), F_e.data(), current.data(), u.data());
  }
  int update(const Joints& q, const Task& F_e, Joints& u) noexcept {
    return update(q.data(), F_e.data(), nullptr, u.data());
  }
  /// The same on raw arrays (q, current, u: n values; F_e: d values).
  int update(const double* q, const double* F_e, const double* current, double* u) noexcept {
    if (!active_) return refuse(u, kInactive);
    if (measured_current && current == nullptr) return refuse(u, kMissingCurrent);
    if (!finite(q, n) || !finite(F_e, d) || (measured_current && !finite(current, n))) return refuse(u, kNonFinite);
    return ::@P@_step(state_.get(), work_.get(), q, F_e, measured_current ? current : nullptr, u);
  }

  /// Inactive: update() returns 0 V (and kInactive) until on_activate. The state is kept (failure(),
  /// sample() stay readable).
  void on_deactivate() noexcept { active_ = false; }
  void on_deactivate(Joints& u) noexcept {
    active_ = false;
    u.fill(0.0);
  }

  /// Releases the storage (ros2_control's on_cleanup); on_configure allocates it again.
  void on_cleanup() noexcept {
    active_ = false;
    initialized_ = false;
    state_.reset();
    work_.reset();
  }

  bool configured() const noexcept { return state_ != nullptr && work_ != nullptr; }
  bool active() const noexcept { return active_; }
  /// Activated at least once and no failure since the last on_activate.
  bool healthy() const noexcept { return initialized_ && state_->failure == kHealthy; }
  /// The controller's failure code (0 while healthy or before the first on_activate).
  int failure() const noexcept { return initialized_ ? static_cast<int>(state_->failure) : kHealthy; }
  /// The sample at which it failed, -1 while healthy.
  std::int64_t failed_at() const noexcept { return failure() != kHealthy ? state_->failed_at : -1; }
  /// Samples stepped since the last on_activate (the next sample's index k; t = k dt).
  std::int64_t sample() const noexcept { return initialized_ ? state_->k : 0; }

  /// Values of info entry `index` (0 .. info_count-1, named by info_name) of the last step; empty
  /// if the index is bad or the controller is not configured.
  Info info(int index) const noexcept {
    Info r;
    if (!configured()) return r;
    int size = 0;
    const double* p = ::@P@_info(work_.get(), index, &size);
    if (p != nullptr && size > 0) {
      r.data = p;
      r.size = static_cast<std::size_t>(size);
    }
    return r;
  }
  /// "X_r", "dX_r", "F_d", "F_ref", "contact", ... ; nullptr for a bad index.
  static const char* info_name(int index) noexcept {
    return (index >= 0 && index < info_count) ? ::@P@_info_names[index] : nullptr;
  }
  /// The index of the entry called `name`, -1 if none (a string search: call it in on_configure).
  static int info_index(const char* name) noexcept {
    if (name == nullptr) return -1;
    for (int i = 0; i < info_count; ++i)
      if (std::strcmp(::@P@_info_names[i], name) == 0) return i;
    return -1;
  }
  /// A short name of an update() code, for logging outside the loop.
  static const char* code_name(int code) noexcept {
    switch (code) {
      case kHealthy: return "healthy";
      case kDiverged: return "diverged";
      case kVoltage: return "implausible voltage";
      case kForceLost: return "force lost";
      case kInactive: return "inactive";
      case kMissingCurrent: return "missing measured current";
      case kNonFinite: return "non-finite input";
      default: return "unknown";
    }
  }

  /// The generated C state (for logging or a checkpoint), nullptr if not configured.
  const State* raw_state() const noexcept { return state_.get(); }

 private:
  static bool finite(const double* v, std::size_t size) noexcept {
    if (v == nullptr) return false;
    for (std::size_t i = 0; i < size; ++i)
      if (!std::isfinite(v[i])) return false;
    return true;
  }
  static int refuse(double* u, int code) noexcept {
    if (u != nullptr)
      for (std::size_t i = 0; i < n; ++i) u[i] = 0.0;
    return code;
  }

  std::unique_ptr<State> state_;
  std::unique_ptr<Work> work_;
  bool active_ = false;
  bool initialized_ = false;
};

}  // namespace @P@
}  // namespace anic_gen

#endif  // ANIC_GEN_@PU@_HPP

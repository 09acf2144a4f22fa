#include "rigs/motion/robot.h"

#include <Eigen/Dense>
#include <cmath>
#include <sstream>

#include "rigs/motion/noise.h"

namespace calbench::rigs {

namespace {
constexpr uint64_t kEncoderStream = 11, kRepeatStream = 12;

RigidTransform DhLinkTransform(const DhLink& l, double theta) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(l.alpha), sa = std::sin(l.alpha);
  Eigen::Matrix3d R;
  R << ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0, sa, ca;
  return {R, Eigen::Vector3d(l.a * ct, l.a * st, l.d)};
}

// Pose error of `current` relative to `target` in the base frame.
Vector6d PoseError(const RigidTransform& target, const RigidTransform& current) {
  Vector6d e;
  e.head<3>() = target.translation() - current.translation();
  e.tail<3>() = LogSO3(target.rotation() * current.rotation().transpose());
  return e;
}
}  // namespace

RigidTransform DhForwardKinematics(const DhChain& chain, const Joints& q) {
  RigidTransform T;
  for (int i = 0; i < 6; ++i) T = T * DhLinkTransform(chain[i], q[i] + chain[i].theta_offset);
  return T;
}

std::optional<Joints> DhInverseKinematics(const DhChain& chain, const RigidTransform& target,
                                          const Joints& q0) {
  constexpr double kStep = 1e-7, kLambda = 1e-3;
  Joints q = q0;
  for (int iter = 0; iter < 200; ++iter) {
    const RigidTransform T = DhForwardKinematics(chain, q);
    const Vector6d e = PoseError(target, T);
    if (e.head<3>().norm() < 1e-6 && e.tail<3>().norm() < 1e-8) return q;
    Matrix6d J;  // numerical Jacobian of the pose error w.r.t. q
    for (int k = 0; k < 6; ++k) {
      Joints dq = q;
      dq[k] += kStep;
      J.col(k) = -(PoseError(target, DhForwardKinematics(chain, dq)) - e) / kStep;
    }
    const Matrix6d JJt = J * J.transpose() + kLambda * kLambda * Matrix6d::Identity();
    q += J.transpose() * JJt.ldlt().solve(e);
  }
  return std::nullopt;
}

SimRobot::SimRobot(std::string name, SimRobotConfig config, std::shared_ptr<Clock> clock)
    : Robot(std::move(name)), config_(std::move(config)), clock_(std::move(clock)), q_(config_.start) {}

void SimRobot::on_configure() {
  if (config_.absent) fail("simulated device marked absent");
}

Joints SimRobot::joint_positions() const {
  Joints q = q_;
  for (int k = 0; k < 6; ++k)
    q[k] += config_.encoder_noise * HashGaussian(config_.seed, kEncoderStream, reads_++);
  return q;
}

RigidTransform SimRobot::forward_kinematics(const Joints& q) const {
  return DhForwardKinematics(config_.dh, q);
}

void SimRobot::move_joints(const Joints& target) {
  require_active("move");
  for (int k = 0; k < 6; ++k) {
    if (!(target[k] >= config_.joint_min[k] && target[k] <= config_.joint_max[k])) {
      std::ostringstream m;
      m << "joint " << k + 1 << " target " << target[k] << " rad outside ["
        << config_.joint_min[k] << ", " << config_.joint_max[k] << "]";
      fail(m.str());
    }
  }
  const double dt = (target - q_).cwiseAbs().maxCoeff() / config_.max_joint_speed;
  clock_->sleep_for(SecondsToNanos(dt));
  q_ = target;
  // Uniform direction, radius ~ r * cbrt(u): uniform in the repeatability ball.
  ++moves_;
  Eigen::Vector3d d;
  for (int k = 0; k < 3; ++k) d[k] = HashGaussian(config_.seed, kRepeatStream, 4 * moves_ + k);
  const double r = config_.repeatability *
                   std::cbrt(HashUniform(config_.seed, kRepeatStream, 4 * moves_ + 3));
  displacement_ = d.normalized() * r;
}

void SimRobot::move_cartesian(const RigidTransform& T_base_wrist) {
  require_active("move");
  const auto q = DhInverseKinematics(config_.dh, T_base_wrist, q_);
  if (!q) fail("Cartesian target unreachable (inverse kinematics did not converge)");
  move_joints(*q);
}

RigidTransform SimRobot::true_T_base_wrist() const {
  const RigidTransform T = DhForwardKinematics(config_.dh, q_ + config_.joint_offset_error);
  return {T.rotation(), T.translation() + displacement_};
}

}  // namespace calbench::rigs

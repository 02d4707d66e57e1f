// Times Pinocchio's kernels with the protocol of `spin bench`: per kernel, `samples` timed
// passes over 64 random configurations, median/p10/p90 of the time per call. Local
// comparison only (Pinocchio is ~1 GB installed; CI does not have it). See run.sh.
// The model is read from MJCF that MuJoCo writes from the same URDF: Pinocchio's URDF parser
// needs urdfdom's headers, which the `pin` wheels do not ship. MJCF rounds to 6 digits; for
// timing that is irrelevant.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/mjcf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s ROBOT.xml (MJCF) [SAMPLES] [TCP_FRAME]\n", argv[0]);
    return 2;
  }
  const int samples = argc > 2 ? std::stoi(argv[2]) : 2000;
  const std::string tcp = argc > 3 ? argv[3] : "panda_tcp";
  pinocchio::Model model;
  pinocchio::mjcf::buildModel(argv[1], model);
  pinocchio::Data data(model);
  const int states = 64;
  std::srand(42);
  std::vector<Eigen::VectorXd> q, v, tau;
  for (int k = 0; k < states; ++k) {
    q.push_back(pinocchio::randomConfiguration(model));
    v.push_back(Eigen::VectorXd::Random(model.nv) * 2.0);
    tau.push_back(Eigen::VectorXd::Random(model.nv) * 10.0);
  }
  const auto frame = model.existFrame(tcp) ? model.getFrameId(tcp) : model.frames.size() - 1;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  std::vector<std::pair<const char*, std::function<void(int)>>> kernels = {
      {"fk", [&](int k) { pinocchio::forwardKinematics(model, data, q[k]); }},
      {"jacobians", [&](int k) { pinocchio::computeJointJacobians(model, data, q[k]); }},
      {"jacobian_dot_qdot",
       [&](int k) {
         pinocchio::forwardKinematics(model, data, q[k], v[k], zero);
         auto a = pinocchio::getFrameClassicalAcceleration(model, data, frame, pinocchio::LOCAL_WORLD_ALIGNED);
         asm volatile("" : : "g"(&a) : "memory");
       }},
      {"rnea", [&](int k) { pinocchio::rnea(model, data, q[k], v[k], tau[k]); }},
      {"crba", [&](int k) { pinocchio::crba(model, data, q[k], pinocchio::Convention::WORLD); }},
      {"aba", [&](int k) { pinocchio::aba(model, data, q[k], v[k], tau[k], pinocchio::Convention::WORLD); }},
  };
  std::printf("{\"robot\": \"%s\", \"dof\": %d, \"samples\": %d, \"states\": %d, \"kernels\": {", model.name.c_str(),
              model.nv, samples, states);
  bool first = true;
  for (auto& [name, f] : kernels) {
    std::vector<double> per_call;
    for (int warm = 1; warm >= 0; --warm) {
      const int count = warm ? std::max(samples / 10, 10) : samples;
      for (int s = 0; s < count; ++s) {
        auto t0 = std::chrono::steady_clock::now();
        for (int k = 0; k < states; ++k) f(k);
        auto t1 = std::chrono::steady_clock::now();
        if (!warm) per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / states);
      }
    }
    std::sort(per_call.begin(), per_call.end());
    auto pct = [&](double p) { return per_call[static_cast<size_t>((per_call.size() - 1) * p + 0.5)]; };
    std::printf("%s\"%s\": {\"median_ns\": %.1f, \"p10_ns\": %.1f, \"p90_ns\": %.1f}", first ? "" : ", ", name, pct(0.5),
                pct(0.1), pct(0.9));
    first = false;
  }
  std::printf("}}\n");
}

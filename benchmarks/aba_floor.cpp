// How long one ABA of a robot takes in C++, without Python (docs/internals.md, "Speed").
//
// The 256-run batch targets of issue 12 lie below four batched ABA per RK4 substep on the
// development machine; this asks whether calling Pinocchio from C++, or compiling its ABA
// from the headers instead of the pin wheel's instantiation, would make the ABA itself cheaper.
// It times pinocchio::aba (WORLD and LOCAL conventions) on a model saved by Pinocchio:
//
//   .venv/bin/python -c "from smnn_pin.robot import load_robot; load_robot('ur5').model.saveToBinary('/tmp/ur5.bin')"
//   P=.venv/lib/python3.11/site-packages/cmeel.prefix
//   DEFS="-DPINOCCHIO_WITH_COLLISION -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
//         -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12"
//   LIBS="-L$P/lib -Wl,-rpath,$P/lib -lpinocchio_default -lboost_serialization -Wno-deprecated-declarations"
//   # the wheel's instantiation (what smnn_pin._kernels calls):
//   g++ -std=c++17 -O2 $DEFS -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -I$P/include -I$P/include/eigen3 \
//       benchmarks/aba_floor.cpp -o /tmp/aba_lib $LIBS && /tmp/aba_lib /tmp/ur5.bin
//   # compiled from the headers at -O3:
//   g++ -std=c++17 -O3 $DEFS -I$P/include -I$P/include/eigen3 \
//       benchmarks/aba_floor.cpp -o /tmp/aba_hdr $LIBS && /tmp/aba_hdr /tmp/ur5.bin
//
// Each build takes 2-3 minutes. Measured on the 2-core development host (UR5), best of 5
// rounds per WORLD ABA: about 2.0 us (instantiation) and 2.1 us (headers, -O3) while the
// host was quiet, 2.5 us (instantiation) while it was busy. LOCAL is no faster.

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <algorithm>
#include <chrono>
#include <iostream>

int main(int argc, char ** argv)
{
  if (argc != 2)
  {
    std::cerr << "usage: aba_floor MODEL.bin (pin.Model.saveToBinary)\n";
    return 2;
  }
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  pinocchio::Data data(model);
  Eigen::VectorXd q = pinocchio::neutral(model), v = Eigen::VectorXd::Constant(model.nv, 0.1),
                  tau = Eigen::VectorXd::Constant(model.nv, 0.3);
  const int n = 200000;
  double sink = 0.0;
  for (const auto conv : {pinocchio::Convention::WORLD, pinocchio::Convention::LOCAL})
  {
    double best = 1e9;
    for (int round = 0; round < 5; ++round)
    {
      const auto start = std::chrono::steady_clock::now();
      for (int i = 0; i < n; ++i)
      {
        q[0] = 1e-9 * i;  // a new configuration each call
        pinocchio::aba(model, data, q, v, tau, conv);
        sink += data.ddq[0];
      }
      const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - start;
      best = std::min(best, wall.count() / n * 1e6);
    }
    std::cout << (conv == pinocchio::Convention::WORLD ? "WORLD" : "LOCAL") << " ABA: " << best
              << " us (best of 5 rounds of " << n << ")\n";
  }
  std::cout << "(checksum " << sink << ")\n";
  return 0;
}

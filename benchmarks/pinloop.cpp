// Times pinocchio::aba (no constraint lines) or pinocchio::constraintDynamics on a model
// read from a text description written by benchmarks/peers.py.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/constraints.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>
using namespace pinocchio;
static SE3 read_se3(std::ifstream& in) {
  Eigen::Matrix3d R; Eigen::Vector3d p;
  for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) in >> R(r, c);
  in >> p[0] >> p[1] >> p[2];
  return SE3(R, p);
}
int main(int argc, char** argv) {
  std::ifstream in(argv[1]);
  Model model;
  std::vector<RigidConstraintModel, Eigen::aligned_allocator<RigidConstraintModel>> constraints;
  std::string kind;
  Eigen::VectorXd q, v, tau;
  while (in >> kind) {
    if (kind == "J") {
      int parent; Eigen::Vector3d axis; in >> parent >> axis[0] >> axis[1] >> axis[2];
      SE3 placement = read_se3(in);
      double m; Eigen::Vector3d c; Eigen::Matrix3d I;
      in >> m >> c[0] >> c[1] >> c[2];
      for (int r = 0; r < 3; ++r) for (int k = 0; k < 3; ++k) in >> I(r, k);
      JointIndex id = model.addJoint(parent, JointModelRevoluteUnaligned(axis), placement,
                                     "j" + std::to_string(model.njoints));
      model.appendBodyToJoint(id, Inertia(m, c, I), SE3::Identity());
    } else if (kind == "C") {
      int j1, j2; in >> j1; SE3 p1 = read_se3(in); in >> j2; SE3 p2 = read_se3(in);
      constraints.push_back(RigidConstraintModel(CONTACT_6D, model, j1, p1, j2, p2, LOCAL));
    } else if (kind == "S") {
      q.resize(model.nq); v.resize(model.nv); tau.resize(model.nv);
      for (int i = 0; i < model.nq; ++i) in >> q[i];
      for (int i = 0; i < model.nv; ++i) in >> v[i];
      for (int i = 0; i < model.nv; ++i) in >> tau[i];
    }
  }
  Data data(model);
  std::vector<RigidConstraintData, Eigen::aligned_allocator<RigidConstraintData>> datas;
  for (auto& cm : constraints) datas.push_back(RigidConstraintData(cm));
  if (!constraints.empty()) initConstraintDynamics(model, data, constraints, datas);
  ProximalSettings settings(1e-12, 0.0, 1);
  const int calls = constraints.empty() ? 20000 : 5000;
  std::vector<double> per;
  double sink = 0;
  for (int b = 0; b < 21; ++b) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) {
      if (constraints.empty()) aba(model, data, q, v, tau);
      else constraintDynamics(model, data, q, v, tau, constraints, datas, settings);
      sink += data.ddq[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    per.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
  }
  std::sort(per.begin(), per.end());
  std::printf("%.3f %g\n", per[10], sink);
}

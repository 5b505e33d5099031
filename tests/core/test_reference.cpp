// External check: joint angles and J = dtheta/dp of the redundant 3PRRR computed by an
// independent public implementation (tests/data/peer-3prrr-kinematics.json, see its "source").
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/kinematics.hpp"

namespace pkmx {
namespace {

Vec2 vec2(const nlohmann::json& j) { return {j.at(0).get<double>(), j.at(1).get<double>()}; }

TEST(PeerReference, InverseKinematicsAndJacobianMatchTenPoses) {
  std::ifstream in(std::string(PKMX_TEST_DATA) + "/peer-3prrr-kinematics.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json doc = nlohmann::json::parse(in);
  const auto& vectors = doc.at("vectors");
  ASSERT_EQ(vectors.size(), 10u);
  for (const auto& v : vectors) {
    Design d;
    for (std::size_t i = 0; i < 3; ++i) {
      Leg& leg = d.legs[i];
      leg.base0 = vec2(v.at("base").at(i));
      leg.rail = vec2(v.at("rail").at(i)).normalized();
      leg.offset = v.at("offset").at(i).get<double>();
      leg.crank_length = v.at("crank_length").at(i).get<double>();
      leg.coupler_length = v.at("coupler_length").at(i).get<double>();
      leg.platform_joint = vec2(v.at("platform_joints").at(i));
    }
    d.characteristic_length = platform_circumradius(d);
    const auto& pj = v.at("pose");
    const Pose p(pj.at(0).get<double>(), pj.at(1).get<double>(), pj.at(2).get<double>());
    const auto mode = WorkingMode::parse(v.at("mode").get<std::string>());
    ASSERT_TRUE(mode.has_value());
    const IkResult ik = inverse_kinematics(d, p, *mode);
    ASSERT_TRUE(ik.reachable) << v.at("id") << ": " << ik.reason();
    const std::string id = v.at("id").get<std::string>();
    for (int i = 0; i < 3; ++i) {
      const double expected = v.at("theta").at(static_cast<std::size_t>(i)).get<double>();
      EXPECT_NEAR(std::remainder(ik.theta()(i) - expected, 2 * M_PI), 0.0, 1e-9) << id << " theta" << i + 1;
    }
    const Mat3 J = jacobians(d, p, ik).J();
    Mat3 expected;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        expected(r, c) = v.at("J").at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
    EXPECT_LT((J - expected).norm(), 1e-9 * expected.norm()) << id << "\nJ=\n" << J << "\npeer=\n" << expected;
  }
}

}  // namespace
}  // namespace pkmx

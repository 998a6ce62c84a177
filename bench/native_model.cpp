// Loads the robot's pinocchio::Model saved by Python (Model.saveToText): armature and gravity
// included, and no URDF parser to link. Its own translation unit, compiled without optimisation
// (Boost.Serialization is slow to compile and this runs once), with the same -march as
// native_anchor.cpp so that both agree on Eigen's alignment.
#include <string>

#include <pinocchio/serialization.hpp>

pinocchio::Model load_model(const std::string& path) {
  pinocchio::Model model;
  model.loadFromText(path);
  return model;
}

// track-marker's inputs: a sequence of volume files (MetaImage .mha/.mhd),
// or a simulated sequence rendered by the volume twin along a trajectory.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/ultrasound/volume.h"

namespace calbench::trackmarker {

// A bad argument of the run (not of one volume): what() names it.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The volume files an argument names, in order: a file; a folder (its .mha
// and .mhd files, sorted by name); a pattern with * ? [ ] (glob(3), sorted).
// Throws InputError naming the argument when it names no volume file.
std::vector<std::filesystem::path> ListVolumeFiles(const std::vector<std::string>& args);

// The twin's trajectory: the marker moves at constant velocity with its
// shaft at a fixed direction and turns at a constant rate; optionally
// displaced at one volume and after it (an injected jump), or moved out of
// the volume from one volume on.
struct Trajectory {
  int volumes = 12;
  double rate_hz = 20;
  Eigen::Vector3d start_mm{0, 0, 30};         // the marker origin at volume 0 (im)
  Eigen::Vector3d velocity_mm_s{5, 0, 0};     // the paper's speeds stay below 10 mm/s
  double pitch_rad = 0.35;                    // shaft direction: eq. 37's phi, psi
  double yaw_rad = 0;
  double roll_rad = 1.0;                      // theta at volume 0 (about z_M, from the twin's M)
  double roll_rate_rad_s = 1.0;
  std::optional<int> jump_at;                 // from this volume on the marker is displaced by jump_mm
  Eigen::Vector3d jump_mm{5, 0, 0};
  std::optional<int> exit_at;                 // from this volume on the marker is out of the volume:
  double exit_advance_mm = 30;                // pushed along the shaft past the far boundary (the shaft stays in view)
};

// T_im_M of volume k. The marker frame's z is the shaft (to the tip).
RigidTransform TrajectoryPose(const Trajectory& trajectory, int k);

}  // namespace calbench::trackmarker

// Where the robot puts the marker's shaft for a calibration location
// (x, z, phi) in the image volume, and where a placed shaft truly is.
//
// Image frame: x lateral, y elevation, z depth (mm). A location (x, z, phi)
// is the shaft line through (x, 0, z) with direction
// u = (0, cos phi, sin phi): phi is the pitch of the shaft out of the
// elevation direction towards depth. The shaft frame has its origin at the
// marker's centre (where ridge positions l are measured from), z along u
// and x = image x; the rotary axis on the robot's wrist turns the shaft
// about that z (the marker's roll theta), which moves no point of the axis.
#pragma once

#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/marker/shape_calibration.h"

namespace calbench::rigs {

struct ShaftPlacement {
  RigidTransform T_base_image;   // the image volume in the robot's base frame
  RigidTransform T_wrist_shaft;  // the shaft frame at roll 0 in the wrist frame (the tool)

  // The shaft frame of a location, marker centre on the image plane y = 0.
  RigidTransform ImageShaft(const MarkerLocation& where) const;
  // The wrist pose that puts the shaft there.
  RigidTransform WristTarget(const MarkerLocation& where) const;
  // The location of a shaft held at T_base_wrist: where its axis crosses
  // y = 0 and its pitch; *t is the marker centre's displacement along u
  // from that crossing. Throws std::invalid_argument for a shaft parallel
  // to the image plane y = 0.
  MarkerLocation LocationOf(const RigidTransform& T_base_wrist, double* t) const;
};

// The paper's 15 calibration locations: pitch 30, 45, 60 deg at the five
// (x, z) points (0, 50), (-15, 35), (15, 35), (-15, 65), (15, 65) mm.
std::vector<MarkerLocation> PaperMarkerLocations();

}  // namespace calbench::rigs

#pragma once
// Detection files (docs/detection_format.md): per-frame 2D instance detections as JSON (what the
// simulator writes to detections/2d/ and what YOLO-seg / Detectron exports give after a small
// conversion: class name, score, box edges, COCO RLE mask), and 3D boxes either as the
// simulator's JSON (detections/3d/, LiDAR frame) or as KITTI label files (camera frame,
// converted to the LiDAR frame here).
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "camera/camera_model.h"
#include "detect/detection.h"
#include "geometry/se3.h"

namespace dspslam::io {

/// Reads a 2D detection file of an image of width × height pixels. Every mask must have that
/// size; a detection without "box" gets the box around its mask. Throws core::InputError
/// "<file>: detections[i].<field>: <what was expected>" for bad content, and "<file>: ..." when
/// the file is missing or not JSON.
std::vector<detect::Detection2D> ReadDetections2D(const std::filesystem::path& path, int width,
                                                  int height);

/// Writes the format ReadDetections2D reads (masks as compressed COCO RLE; detections with an
/// empty mask are written without one). frame < 0 / t_ns < 0 leave those keys out. Atomic.
void WriteDetections2D(const std::filesystem::path& path,
                       const std::vector<detect::Detection2D>& detections, int width, int height,
                       int frame = -1, int64_t t_ns = -1);

/// Reads 3D boxes, in the LiDAR frame. The content decides the format: JSON (the simulator's
/// detections/3d files, "frame": "lidar") or a KITTI label file (one object per line,
/// `type trunc occ alpha x1 y1 x2 y2 h w l x y z ry [score]`, camera frame, location = bottom
/// centre), which is converted with T_cam_lidar (maps LiDAR points into that camera frame).
/// KITTI types map to our classes by KittiTypeToClass; DontCare and Misc lines are skipped.
/// Errors: "<file>: detections[i].<field>: ..." (JSON) or "<file>:<line>: ..." (KITTI).
std::vector<detect::Detection3D> ReadDetections3D(
    const std::filesystem::path& path, const geometry::SE3& T_cam_lidar = geometry::SE3());

/// Writes the simulator's 3D JSON format (centre, dimensions, yaw and the full pose). Atomic.
void WriteDetections3D(const std::filesystem::path& path,
                       const std::vector<detect::Detection3D>& detections, int scan = -1,
                       int64_t t_ns = -1);

/// Writes 3D boxes (LiDAR frame) as a KITTI label file, the camera frame of T_cam_lidar: one
/// line `Type 0.00 0 alpha x1 y1 x2 y2 h w l x y z ry score` per box (Type by KittiTypeName,
/// location = bottom centre, alpha = ry − atan2(x, z), the 2D box around the projected corners
/// clipped to the image). Boxes whose centre is not in front of the camera or none of whose
/// corners lands in the image are left out (KITTI labels what the camera sees). Reads back with
/// ReadDetections3D. Atomic.
void WriteKittiLabels(const std::filesystem::path& path,
                      const std::vector<detect::Detection3D>& boxes,
                      const geometry::SE3& T_cam_lidar, const camera::CameraModel& camera);

/// The KITTI type a class is written as: car → Car, pedestrian → Pedestrian, motorcycle →
/// Cyclist, bus → Truck (so KittiTypeToClass reads each back); other classes as they are.
std::string KittiTypeName(std::string_view cls);

/// Our class for a KITTI object type: Car, Van → car; Truck, Tram → bus; Pedestrian,
/// Person_sitting → pedestrian; Cyclist → motorcycle; our own names pass through; DontCare and
/// Misc → "" (skip). nullopt for anything else.
std::optional<std::string> KittiTypeToClass(std::string_view type);

/// One KITTI label box (camera frame: x right, y down, z forward; location = bottom centre;
/// ry about the camera y axis, 0 = the object's length along camera x) as a LiDAR-frame
/// Detection3D: centre lifted by h/2 along camera −y, yaw of the box's length axis projected
/// onto the LiDAR x-y plane.
detect::Detection3D KittiBoxToLidar(const geometry::Vec3& location_cam, double h, double w,
                                    double l, double ry, const geometry::SE3& T_cam_lidar);

}  // namespace dspslam::io

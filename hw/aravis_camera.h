#pragma once
// The Aravis camera back end (GigE Vision, USB3 Vision) behind hw::Camera.
//
// At open ExposureAuto and GainAuto are turned Off where the camera has them (SFNC names; Aravis
// 0.8 arvcamera.c arv_camera_is_exposure_auto_available / arv_camera_set_exposure_time_auto and
// the gain pair; Aravis's fake camera has GainAuto, register 0x114, and no ExposureAuto) and read
// back; one that stays on is a DeviceError. Exposure and gain go through
// arv_camera_set_exposure_time / arv_camera_set_gain, which fall back to ExposureTimeAbs and the
// integer GainRaw on cameras (like Aravis's fake) without the SFNC names; each write is read back
// and the applied value is the one frames report. The hardware trigger is the rig's
// trigger_source / trigger_activation (SFNC TriggerSource, TriggerActivation), set after
// arv_camera_set_trigger (which selects FrameStart, turns TriggerMode On and picks RisingEdge)
// and read back. Frames come through a bounded pool of buffer_count buffers; a frame that arrives
// incomplete (lost packets) is dropped and, with a software trigger, triggered again, up to
// max_incomplete_retries times (Frame::retries counts them). On GigE the stream socket buffer is
// fixed at socket_buffer_bytes, because the default one loses packets of the first large frame.
// Pixels: Mono8 -> CV_8UC1, Mono16 -> CV_16UC1, RGB8 -> CV_8UC3 BGR, RGB16 -> CV_16UC3 BGR,
// Bayer{RG,GB,GR,BG}8 -> debayered to CV_8UC3 BGR with cv::cvtColor. 16-bit samples are
// little-endian, as GigE Vision and USB3 Vision send them, and pass unscaled: the rig's bit_depth
// says how many low bits the sensor fills (capture's saturation level is 2^bit_depth - 1).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rig.h"
#include "hw/camera.h"

namespace srf::hw {

struct AravisOptions {
  int buffer_count = 4;
  int max_incomplete_retries = 3;
  int socket_buffer_bytes = 4 << 20;
  // GigE: let Aravis read the stream through a packet socket where it can (needs
  // CAP_NET_RAW); false forces the standard UDP socket, whose buffer socket_buffer_bytes sets.
  bool packet_socket = true;
};

// Opens the camera whose Aravis device id or serial number is config.address (empty: the only
// camera found). Throws DeviceError naming config.id and what was found instead.
std::unique_ptr<Camera> OpenAravisCamera(const CameraConfig& config, AravisOptions options = {});

// PFNC RGB16 (R, G, B, 16 bits each), which Aravis 0.8 has no ARV_PIXEL_FORMAT_ name for.
inline constexpr uint32_t kPfncRgb16 = 0x02300033;

struct AravisDeviceInfo {
  std::string id, vendor, model, serial, protocol, address;
};
// Every camera Aravis discovers now (GigE Vision on all interfaces, USB3 Vision).
std::vector<AravisDeviceInfo> ListAravisCameras();

// Converts one image buffer in a GenICam pixel format (PFNC code) to a cv::Mat as described
// above. Each line is followed by row_padding bytes (SFNC PaddingX, "horizontal padding of data
// following the last pixel of a line, in bytes"; Aravis hands it out as the x_padding of
// arv_buffer_get_image_padding), so line y starts at y * (width * bytes per pixel + row_padding).
// Checks that size holds the lines; DeviceError naming `device` otherwise, or for a format it
// does not handle.
cv::Mat ConvertAravisImage(const void* data, size_t size, int width, int height,
                           uint32_t pixel_format, const std::string& device,
                           size_t row_padding = 0);

// The warning for a GigE Vision stream read through a UDP socket whose receive buffer the kernel
// caps below what is needed: setsockopt(SO_RCVBUF) is limited to net.core.rmem_max (socket(7)),
// and Aravis 0.8 (arvgvstream.c, _update_socket) asks for socket_buffer_bytes without checking
// what it got, so a frame larger than the granted buffer loses packets whenever the reading
// thread is late. Needed: the larger of one frame (payload_bytes) and the buffer asked for.
// Empty when rmem_max_bytes is enough or unknown (< 0).
std::string RmemMaxWarning(const std::string& device, int64_t rmem_max_bytes,
                           int64_t socket_buffer_bytes, int64_t payload_bytes);
// net.core.rmem_max from /proc/sys/net/core/rmem_max, or -1 where it cannot be read (a kernel
// may hide it from network namespaces other than the first).
int64_t ReadRmemMax();

}  // namespace srf::hw

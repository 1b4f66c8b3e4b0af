#include "sim/gv_fake_camera.h"

#include <unistd.h>

#include <atomic>
#include <cstring>
#include <mutex>

#include <arv.h>
#include <fmt/format.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "hw/aravis_camera.h"
#include "sim/sensor.h"
#include "sim/sim_camera.h"

namespace srf::sim {

struct GvFakeCamera::Context {
  std::shared_ptr<SimWorld> world;
  std::shared_ptr<WorldState> state;
  int camera = 0;
  std::atomic<int64_t>* frames = nullptr;
};

namespace {

// How often the fake's thread looks for a software trigger while it waits in trigger mode
// (Aravis's default is 25 Hz, a 40 ms wait for a trigger on average 20 ms; a real camera answers
// within microseconds).
constexpr double kTriggerPollHz = 200;

// The GenICam pixel formats the fake streams, by PFNC code, with the simulator's name for each.
struct FakeFormat {
  uint32_t pfnc;
  const char* name;
};
constexpr FakeFormat kFormats[] = {
    {ARV_PIXEL_FORMAT_MONO_8, "Mono8"},        {ARV_PIXEL_FORMAT_MONO_16, "Mono16"},
    {ARV_PIXEL_FORMAT_RGB_8_PACKED, "RGB8"},   {hw::kPfncRgb16, "RGB16"},
    {ARV_PIXEL_FORMAT_BAYER_RG_8, "BayerRG8"}, {ARV_PIXEL_FORMAT_BAYER_GB_8, "BayerGB8"},
    {ARV_PIXEL_FORMAT_BAYER_GR_8, "BayerGR8"}, {ARV_PIXEL_FORMAT_BAYER_BG_8, "BayerBG8"}};

// Called by the fake camera's thread for every frame it streams.
void FillFromSimulator(ArvBuffer* buffer, void* data, guint32 exposure_time_us, guint32 gain,
                       ArvPixelFormat pixel_format) {
  auto* ctx = static_cast<GvFakeCamera::Context*>(data);
  // The fake hands its own buffer, already checked against the payload of the current Width,
  // Height and PixelFormat, to the generator to fill (as its built-in pattern does). Its
  // received size is not yet set, so the size comes from the image geometry.
  auto* bytes =
      static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  const int bw = arv_buffer_get_image_width(buffer), bh = arv_buffer_get_image_height(buffer);
  if (!bytes || bw <= 0 || bh <= 0) return;
  const char* name = nullptr;
  for (const FakeFormat& f : kFormats)
    if (f.pfnc == pixel_format) name = f.name;
  PixelFormatInfo format;
  // Only formats of kFormats can be chosen through the fake's GenICam description.
  if (!name || !ParsePixelFormat(name, &format)) {
    spdlog::warn("fake camera: pixel format 0x{:08X} is not simulated; sending black",
                 uint32_t(pixel_format));
    return;
  }
  const int channels = format.layout == SampleLayout::kRgb ? 3 : 1;
  const int bytes_per_sample = format.container_bits / 8;
  const size_t row_bytes = size_t(bw) * channels * bytes_per_sample;
  const size_t size = row_bytes * bh;
  std::memset(bytes, 0, size);
  const WorldSnapshot snap = ctx->state->Snapshot();
  const Image radiance = ctx->world->Render(ctx->camera, snap);
  const CameraConfig& cam = ctx->world->true_rig().cameras.at(ctx->camera);
  const Sensor sensor(ctx->world->config().sensor, std::min(cam.bit_depth, format.container_bits));
  const uint64_t seed = CaptureUnitSeed(ctx->world->config().seed, ctx->camera, snap,
                                        double(exposure_time_us), double(gain));
  const cv::Mat dn =
      sensor.ExposeRaw(radiance, exposure_time_us * 1e-6, double(gain), format, seed);
  const int w = std::min(bw, dn.cols), h = std::min(bh, dn.rows);
  for (int y = 0; y < h && size_t(y + 1) * row_bytes <= size; ++y) {
    unsigned char* out = bytes + size_t(y) * row_bytes;
    if (channels == 3 && bytes_per_sample == 1) {
      // GenICam RGB8 is R, G, B; OpenCV keeps B, G, R.
      const auto* in = dn.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < 3; ++k) out[3 * x + k] = in[x][2 - k];
    } else if (channels == 3) {
      // RGB16 likewise, each sample little-endian as GigE Vision sends it (this host's order).
      const auto* in = dn.ptr<cv::Vec3w>(y);
      auto* out16 = reinterpret_cast<uint16_t*>(out);
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < 3; ++k) out16[3 * x + k] = in[x][2 - k];
    } else {
      std::memcpy(out, dn.ptr(y), size_t(w) * bytes_per_sample);  // GigE Vision: little-endian
    }
  }
  ctx->frames->fetch_add(1);
}

// Aravis's own GenICam description of its fake camera with an RGB16 entry added to PixelFormat
// (the fake itself streams any format its description offers: the payload is Width x Height x
// the PFNC code's bits per pixel, and the pixels are ours to fill).
std::string FakeGenicamXml() {
  ArvFakeCamera* plain = arv_fake_camera_new("SRFXML");
  if (!plain) throw DeviceError("fake camera", "Aravis could not make a fake camera");
  size_t size = 0;
  const char* xml = arv_fake_camera_get_genicam_xml(plain, &size);
  std::string out(xml ? xml : "", xml ? size : 0);
  g_object_unref(plain);
  const size_t enumeration = out.find("<Enumeration Name=\"PixelFormat\"");
  const size_t value =
      enumeration == std::string::npos ? std::string::npos : out.find("<pValue>", enumeration);
  if (value == std::string::npos)
    throw DeviceError("fake camera",
                      "Aravis's fake camera description has no PixelFormat "
                      "enumeration to add RGB16 to");
  if (out.find("Name=\"RGB16\"", enumeration) > value)
    out.insert(value, fmt::format("<EnumEntry Name=\"RGB16\" NameSpace=\"Standard\"><Value>{}"
                                  "</Value></EnumEntry>\n\t\t",
                                  hw::kPfncRgb16));
  return out;
}

}  // namespace

GvFakeCamera::GvFakeCamera(std::shared_ptr<SimWorld> world, std::shared_ptr<WorldState> state,
                           int camera, const std::string& interface_address,
                           const std::string& serial)
    : serial_(serial), context_(std::make_unique<Context>()) {
  context_->world = std::move(world);
  context_->state = std::move(state);
  context_->camera = camera;
  context_->frames = &frames_;
  // The fake reads its description from a file, once, while it is made.
  static std::atomic<int> files{0};
  const fs::path xml_path =
      fs::temp_directory_path() / fmt::format("srf-fake-camera-{}-{}.xml", ::getpid(), files++);
  WriteFileAtomic(xml_path, FakeGenicamXml());
  ArvGvFakeCamera* fake =
      arv_gv_fake_camera_new_full(interface_address.c_str(), serial.c_str(), xml_path.c_str());
  std::error_code ec;
  fs::remove(xml_path, ec);
  if (!fake || !arv_gv_fake_camera_is_running(fake)) {
    if (fake) g_object_unref(fake);
    throw DeviceError(serial, fmt::format("cannot start a fake GigE Vision camera on {} (address "
                                          "in use by another fake, or no such interface)",
                                          interface_address));
  }
  ArvFakeCamera* device = arv_gv_fake_camera_get_fake_camera(fake);
  arv_fake_camera_set_trigger_frequency(device, kTriggerPollHz);
  arv_fake_camera_set_fill_pattern(device, FillFromSimulator, context_.get());
  fake_ = fake;
}

GvFakeCamera::~GvFakeCamera() {
  if (fake_) g_object_unref(static_cast<ArvGvFakeCamera*>(fake_));
}

}  // namespace srf::sim

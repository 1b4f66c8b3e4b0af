#include "sim/gv_fake_camera.h"

#include <atomic>
#include <cstring>

#include <arv.h>
#include <fmt/format.h>

#include "core/error.h"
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
  PixelFormatInfo format;
  int bytes_per_sample = 1, channels = 1;
  if (pixel_format == ARV_PIXEL_FORMAT_MONO_16) {
    ParsePixelFormat("Mono16", &format);
    bytes_per_sample = 2;
  } else if (pixel_format == ARV_PIXEL_FORMAT_RGB_8_PACKED) {
    ParsePixelFormat("RGB8", &format);
    channels = 3;
  } else {
    ParsePixelFormat("Mono8", &format);
  }
  const size_t size = size_t(bw) * bh * channels * bytes_per_sample;
  std::memset(bytes, 0, size);
  const WorldSnapshot snap = ctx->state->Snapshot();
  const Image radiance = ctx->world->Render(ctx->camera, snap);
  const CameraConfig& cam = ctx->world->true_rig().cameras.at(ctx->camera);
  const Sensor sensor(ctx->world->config().sensor, std::min(cam.bit_depth, format.container_bits));
  const uint64_t seed = CaptureUnitSeed(ctx->world->config().seed, ctx->camera, snap,
                                        double(exposure_time_us), double(gain));
  const cv::Mat dn = sensor.Expose(radiance, exposure_time_us * 1e-6, double(gain), format, seed);
  const int w = std::min(bw, dn.cols), h = std::min(bh, dn.rows);
  const size_t row_bytes = size_t(bw) * channels * bytes_per_sample;
  for (int y = 0; y < h && size_t(y + 1) * row_bytes <= size; ++y) {
    unsigned char* out = bytes + size_t(y) * row_bytes;
    if (channels == 3) {
      // GenICam RGB8 is R, G, B; OpenCV keeps B, G, R.
      const cv::Vec3b* in = dn.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w; ++x) {
        out[3 * x] = in[x][2];
        out[3 * x + 1] = in[x][1];
        out[3 * x + 2] = in[x][0];
      }
    } else {
      std::memcpy(out, dn.ptr(y), size_t(w) * bytes_per_sample);  // GigE Vision: little-endian
    }
  }
  ctx->frames->fetch_add(1);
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
  ArvGvFakeCamera* fake = arv_gv_fake_camera_new(interface_address.c_str(), serial.c_str());
  if (!fake || !arv_gv_fake_camera_is_running(fake)) {
    if (fake) g_object_unref(fake);
    throw DeviceError(serial, fmt::format("cannot start a fake GigE Vision camera on {} (address "
                                          "in use by another fake, or no such interface)",
                                          interface_address));
  }
  arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(fake), FillFromSimulator,
                                   context_.get());
  fake_ = fake;
}

GvFakeCamera::~GvFakeCamera() {
  if (fake_) g_object_unref(static_cast<ArvGvFakeCamera*>(fake_));
}

}  // namespace srf::sim

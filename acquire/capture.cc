#include "acquire/capture.h"

#include <sys/statvfs.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "acquire/bracket.h"
#include "acquire/hdr.h"
#include "acquire/journal.h"
#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::acquire {
namespace {

using nlohmann::json;

constexpr uint64_t kDiskReserve = uint64_t(8) << 20;  // never fill the disk to the last byte
constexpr const char* kJournalFormat = "srfkit-capture-journal";
constexpr int kAxisRetries = 2;        // repeats of a failed move
constexpr double kHomeTimeoutS = 120;  // a homing run of the slowest axis, with margin

double WallNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

uint64_t StatvfsFree(const fs::path& path) {
  fs::path p = path;
  while (!p.empty() && !fs::exists(p)) p = p.parent_path();
  struct statvfs s {};
  if (::statvfs(p.empty() ? "." : p.c_str(), &s) != 0)
    throw RuntimeError(fmt::format("cannot read the free space of {}", path.string()));
  return uint64_t(s.f_bavail) * uint64_t(s.f_frsize);
}

std::string Bytes(double b) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int i = 0;
  while (b >= 1024 && i < 4) b /= 1024, ++i;
  return fmt::format("{:.1f} {}", b, unit[i]);
}

// A bounded queue between two pipeline threads. Close() lets the consumer drain what is there;
// Abort() drops it. Push returns false once either was called.
template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(size_t capacity) : capacity_(capacity) {}
  bool Push(T item) {
    std::unique_lock l(mu_);
    not_full_.wait(l, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  std::optional<T> Pop() {
    std::unique_lock l(mu_);
    not_empty_.wait(l, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return std::nullopt;
    T item = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return item;
  }
  void Close() {
    std::lock_guard l(mu_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }
  void Abort() {
    std::lock_guard l(mu_);
    closed_ = true;
    items_.clear();
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  std::mutex mu_;
  std::condition_variable not_full_, not_empty_;
  std::deque<T> items_;
  size_t capacity_;
  bool closed_ = false;
};

// Writes kept raw frames (PNG and sidecar) on a thread of its own, in the order posted, while
// the capture goes on; Wait(unit) returns once every frame posted for the unit is on disk.
class RawWriter {
 public:
  RawWriter() : thread_([this] { Loop(); }) {}
  ~RawWriter() { Close(); }
  void Post(int unit, fs::path path, cv::Mat image, std::string sidecar) {
    std::lock_guard l(mu_);
    ++pending_[unit];
    jobs_.push_back({unit, std::move(path), std::move(image), std::move(sidecar)});
    cv_.notify_all();
  }
  // Rethrows the first failed write (a full disk, say): the unit is not complete.
  void Wait(int unit) {
    std::unique_lock l(mu_);
    cv_.wait(l, [&] { return error_ || pending_[unit] == 0; });
    if (error_) std::rethrow_exception(error_);
    pending_.erase(unit);
  }
  // Writes what was posted, then ends the thread.
  void Close() {
    {
      std::lock_guard l(mu_);
      closed_ = true;
      cv_.notify_all();
    }
    if (thread_.joinable()) thread_.join();
  }

 private:
  struct Job {
    int unit;
    fs::path path;
    cv::Mat image;
    std::string sidecar;
  };
  void Loop() {
    for (;;) {
      Job job;
      {
        std::unique_lock l(mu_);
        cv_.wait(l, [&] { return closed_ || !jobs_.empty(); });
        if (jobs_.empty()) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      std::exception_ptr error;
      try {
        if (!error_) WritePng(job.path, job.image, job.sidecar);
      } catch (...) {
        error = std::current_exception();
      }
      std::lock_guard l(mu_);
      if (error && !error_) error_ = error;
      --pending_[job.unit];
      cv_.notify_all();
    }
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  std::map<int, int> pending_;
  std::exception_ptr error_;
  bool closed_ = false;
  std::thread thread_;
};

hw::TableContent ContentOf(UnitKind k) {
  switch (k) {
    case UnitKind::kBackground:
    case UnitKind::kBacklight:
      return hw::TableContent::kEmpty;
    case UnitKind::kTarget:
      return hw::TableContent::kTarget;
    case UnitKind::kMirrorSphere:
      return hw::TableContent::kMirrorSphere;
    case UnitKind::kObject:
    case UnitKind::kObjectBacklit:
      return hw::TableContent::kObject;
  }
  return hw::TableContent::kObject;
}

// The unit's file stem for one camera (docs/FORMATS.md), without the extension.
std::string Stem(const Rig& rig, const CaptureUnit& u, int camera) {
  const std::string& id = rig.cameras[camera].id;
  switch (u.kind) {
    case UnitKind::kBackground:
      return layout::BackgroundStem(id, u.step);
    case UnitKind::kBacklight:
      return layout::BacklitStem(id, u.step);
    case UnitKind::kTarget:
      return layout::TargetStem(id, u.step);
    case UnitKind::kMirrorSphere:
      return layout::SphereStem(id, u.arm_position, u.lamp);
    case UnitKind::kObject:
      return layout::HdrStem(id, u.step, u.arm_position, u.lamp);
    case UnitKind::kObjectBacklit:
      return layout::ObjectBacklitStem(id, u.step);
  }
  return {};
}

// Reads options written by OptionsToJson back, field by field. An option added after a journal
// was written (kOptionsAddedLater) is absent from it and takes its default, which is what that
// capture did; every other key must be there.
CaptureOptions OptionsFromJournal(const json& j, const std::string& file) {
  CaptureOptions o;
  o.Visit([&](const char* key, auto& field, const char*) {
    using T = std::decay_t<decltype(field)>;
    if (!j.contains(key)) {
      if (IsCaptureOptionAddedLater(key)) return;
      throw InputError(file, fmt::format("options.{}", key), "expected a value");
    }
    const json& v = j[key];
    bool ok = false;
    if constexpr (std::is_same_v<T, std::string> || NamedEnum<T>)
      ok = v.is_string();
    else if constexpr (std::is_same_v<T, bool>)
      ok = v.is_boolean();
    else if constexpr (std::is_integral_v<T>)
      ok = v.is_number_integer();
    else
      ok = v.is_number();
    if (!ok) throw InputError(file, fmt::format("options.{}", key), "expected a value of its type");
    if constexpr (NamedEnum<T>)
      field = EnumFromName<T>(v.get<std::string>(), file, fmt::format("options.{}", key));
    else
      field = v.get<T>();
  });
  if (const std::string m = o.Check(); !m.empty()) throw InputError(file, "options", m);
  return o;
}

int ContainerBits(const CameraConfig& c) {
  const std::string& f = c.pixel_format;
  return (f == "Mono8" || f == "RGB8" || f.rfind("Bayer", 0) == 0) ? 8 : 16;
}

int SaturationLevel(const CameraConfig& c) {
  return (1 << std::min(c.bit_depth, ContainerBits(c))) - 1;
}

int MedianLevel(const cv::Mat& m) {
  std::vector<int> v;
  const int64_t n = int64_t(m.total()) * m.channels();
  v.reserve(size_t(n));
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  for (int64_t i = 0; i < n; ++i)
    v.push_back(c.depth() == CV_8U ? c.ptr<uint8_t>()[i] : c.ptr<uint16_t>()[i]);
  std::nth_element(v.begin(), v.begin() + n / 2, v.end());
  return v[size_t(n / 2)];
}

struct CameraShot {
  cv::Mat image;
  double exposure_s = 0;
  double gain = 0;
  double timestamp_s = 0;
};

// One unit as grabbed: per camera, the kept bracket and every exposure taken.
struct Grabbed {
  int index = 0;
  CaptureUnit unit;
  std::vector<Bracket> brackets;
  std::vector<std::vector<std::string>> raw;  // with keep_raw: every kept frame's file
  std::vector<int> taken, kept;               // exposures per camera: taken, and merged
  int retries = 0;
  double device_s = 0;
  double start_wall = 0;
};

struct Merged {
  Grabbed g;
  std::vector<HdrResult> hdr;
};

class Capturer {
 public:
  Capturer(const CaptureRequest& r) : req_(r) {}
  CaptureSummary Run();

 private:
  void OpenScan();
  // Sets up and starts the cameras, energizes and homes the axes, and measures the responses.
  void StartDevices();
  // Grabs the units not yet in the journal, in plan order, into the merge queue; stops early on
  // a pipeline error or a stop request.
  void GrabPending(const std::vector<int>& pending);
  void SummarizeTimes(double start, double tail_start, double tail_device_start);
  // Takes the frames for the response (device work); RecoverResponses computes and records the
  // curves from them.
  void MeasureResponse();
  void RecoverResponses();
  Grabbed GrabUnit(int index, const CaptureUnit& u);
  // Called with each camera's frame as soon as it is grabbed, while the others still transfer.
  using OnShot = std::function<void(size_t k, const CameraShot& shot)>;
  std::vector<CameraShot> Round(const std::vector<int>& cams, const std::vector<double>& times_s,
                                int* retries, double* device_s, const OnShot& on_shot = {});
  void HomeAxes();
  void MoveAxis(hw::StepperAxis* axis, const AxisConfig& config, double* current_deg,
                double target_deg, double* device_s);
  void SetLamps(const std::vector<bool>& lamps_on, bool backlight);
  void Place(hw::TableContent content);
  void MergeLoop();
  void WriteLoop();
  void WriteUnit(Merged& m);
  void Shutdown() noexcept;
  uint64_t FreeBytes() const {
    return req_.free_bytes ? req_.free_bytes(scan_root_) : StatvfsFree(scan_root_);
  }
  uint64_t UnitBytes(const CaptureUnit&) const;
  template <typename F>
  auto Device(F&& f) {
    const double t0 = WallNow();
    struct Add {
      double t0;
      double* sum;
      ~Add() { *sum += WallNow() - t0; }
    } add{t0, &times_.device_call_s};
    return f();
  }

  const CaptureRequest& req_;
  fs::path scan_root_;
  Rig rig_;
  CaptureOptions options_;
  CapturePlan plan_;
  std::optional<ScanFolder> scan_;
  std::unique_ptr<ScanLock> lock_;
  std::optional<Journal> journal_;
  std::set<int> done_;
  std::vector<ResponseCurve> responses_;
  struct ResponseFrames {
    std::vector<bool> have;  // curve already journaled
    std::vector<cv::Mat> dark;
    std::vector<Bracket> dense;
  };
  std::unique_ptr<ResponseFrames> response_frames_;
  hw::RigDevices dev_;
  std::vector<double> exposure_set_us_;  // per camera, what was last set
  double table_deg_ = 0, arm_deg_ = 0;
  std::optional<hw::TableContent> content_;
  // Where the time went (CaptureSummary's figures), each sum written by one thread only.
  struct Times {
    double device_call_s = 0, device_model_s = 0;
    double analysis_s = 0, queue_wait_s = 0;  // control thread
    double merge_busy_s = 0;                  // merge thread
    double write_busy_s = 0;                  // writer thread
  } times_;

  std::unique_ptr<RawWriter> raw_writer_;
  std::unique_ptr<BoundedQueue<Grabbed>> grabbed_;
  std::unique_ptr<BoundedQueue<Merged>> merged_;
  std::mutex error_mu_;
  std::exception_ptr pipeline_error_;
  std::atomic<bool> abort_{false};
  bool recover_on_control_thread_ = true;  // the adaptive bracket decides from the curves
  std::unique_ptr<Progress> progress_;
  CaptureSummary sum_;
};

void Capturer::OpenScan() {
  scan_root_ = req_.scan;
  if (!req_.resume) {
    options_ = req_.options;
    if (const std::string m = options_.Check(); !m.empty()) throw InputError("<flags>", "", m);
    const std::string rig_text = ReadFile(req_.rig_path);
    rig_ = LoadRig(req_.rig_path.string());
    plan_ = PlanCapture(rig_, options_);
    // The whole plan's output must fit before anything is written.
    const uint64_t need = uint64_t(plan_.hdr_bytes) +
                          (options_.keep_raw ? uint64_t(plan_.raw_bytes) : 0) + kDiskReserve;
    const uint64_t free = FreeBytes();
    if (free < need)
      throw RuntimeError(
          fmt::format("not enough free space for {}: the plan needs up to {}, {} free",
                      scan_root_.string(), Bytes(double(need)), Bytes(double(free))));
    scan_.emplace(ScanFolder::Create(scan_root_));
    lock_ = std::make_unique<ScanLock>(scan_root_);
    WriteFileAtomic(scan_root_ / layout::kRig, rig_text);
    journal_.emplace(Journal::Open(scan_root_ / layout::kJournal));
    journal_->Append({{"type", "header"},
                      {"format", kJournalFormat},
                      {"format_version", 1},
                      {"rig_sha256", Sha256Hex(rig_text)},
                      {"units", plan_.units.size()},
                      {"options", OptionsToJson(options_)}});
    return;
  }
  scan_.emplace(ScanFolder::Open(scan_root_));
  lock_ = std::make_unique<ScanLock>(scan_root_);
  const fs::path jpath = scan_root_ / layout::kJournal;
  if (!fs::exists(jpath))
    throw InputError(jpath.string(), "", "expected the capture journal of the scan to resume");
  journal_.emplace(Journal::Open(jpath));
  const auto& lines = journal_->lines();
  if (lines.empty() || lines[0].value("type", "") != "header" ||
      lines[0].value("format", "") != kJournalFormat || lines[0].value("format_version", 0) != 1)
    throw InputError(
        jpath.string(), "header",
        fmt::format("expected a first line with format \"{}\", version 1", kJournalFormat), 1);
  const std::string rig_text = ReadFile(scan_root_ / layout::kRig);
  if (lines[0].value("rig_sha256", "") != Sha256Hex(rig_text))
    throw InputError((scan_root_ / layout::kRig).string(), "",
                     "expected the rig file the capture started with (its digest differs)");
  rig_ = LoadRig((scan_root_ / layout::kRig).string());
  options_ = OptionsFromJournal(lines[0]["options"], jpath.string());
  plan_ = PlanCapture(rig_, options_);
  // Temporaries of a killed writer are not records; a unit whose files went missing is redone.
  for (const auto& e : fs::recursive_directory_iterator(scan_root_))
    if (e.is_regular_file() && e.path().filename().string().find(".tmp.") != std::string::npos)
      fs::remove(e.path());
  for (size_t i = 1; i < lines.size(); ++i) {
    const json& l = lines[i];
    if (l.value("type", "") != "unit") continue;
    bool complete = true;
    for (const auto& f : l["files"]) complete &= fs::exists(scan_root_ / f.get<std::string>());
    if (complete) done_.insert(l["unit"].get<int>());
  }
}

void Capturer::Place(hw::TableContent content) {
  if (content_ == content) return;
  if (req_.op) req_.op->Place(content);
  content_ = content;
}

void Capturer::SetLamps(const std::vector<bool>& on, bool backlight) {
  Device([&] {
    for (size_t l = 0; l < on.size(); ++l) dev_.lamps->Set(int(l), on[l]);
    if (rig_.backlight) dev_.lamps->Set(int(rig_.lamps.size()), backlight);
    return 0;
  });
}

// Before the first move, every axis with a home switch goes to it: its position is 0 there, which
// is where the capture believes it starts.
void Capturer::HomeAxes() {
  const std::pair<hw::StepperAxis*, const AxisConfig*> axes[] = {
      {dev_.turntable.get(), &rig_.turntable},
      {dev_.lamp_arm.get(), rig_.lamp_arm ? &*rig_.lamp_arm : nullptr}};
  for (const auto& a : axes) {
    hw::StepperAxis* axis = a.first;
    if (!axis || !a.second || !a.second->home_switch) continue;
    spdlog::info("homing axis {}", axis->id());
    Device([&] {
      axis->Home(kHomeTimeoutS);
      return 0;
    });
  }
  table_deg_ = 0;
  arm_deg_ = 0;
}

void Capturer::MoveAxis(hw::StepperAxis* axis, const AxisConfig& c, double* current, double target,
                        double* device_s) {
  if (!axis || *current == target) return;
  const double t = MoveSeconds(c, target - *current);
  // A move that fails is repeated after energizing again (which also leaves safe start, where a
  // late keep-alive puts a Tic); a stalled or vanished axis fails again and ends the capture.
  for (int attempt = 0;; ++attempt) {
    try {
      Device([&] {
        axis->MoveTo(target, c.speed_deg_s, c.accel_deg_s2);
        axis->WaitUntilThere(c.tolerance_deg, 2 * t + 5.0);
        return 0;
      });
      break;
    } catch (const DeviceError& e) {
      if (attempt >= kAxisRetries) throw;
      spdlog::warn("{}; energizing axis {} again and repeating the move ({} of {})", e.what(),
                   axis->id(), attempt + 1, kAxisRetries);
      Device([&] {
        axis->Energize();
        return 0;
      });
    }
  }
  *current = target;
  *device_s += t;
}

// One trigger round: each listed camera exposes for its time, all triggered together.
std::vector<CameraShot> Capturer::Round(const std::vector<int>& cams,
                                        const std::vector<double>& times_s, int* retries,
                                        double* device_s, const OnShot& on_shot) {
  std::vector<CameraShot> shots(cams.size());
  double slowest = 0;
  auto trigger = [&](int c) {
    // Frames still waiting belong to earlier triggers: never to this exposure or lamp.
    sum_.late_frames += dev_.cameras[c]->PrepareTrigger();
    if (dev_.triggers[c])
      dev_.triggers[c]->Pulse(1e-4);
    else
      dev_.cameras[c]->Trigger();
  };
  Device([&] {
    for (size_t k = 0; k < cams.size(); ++k) {
      const int c = cams[k];
      const double us = times_s[k] * 1e6;
      if (exposure_set_us_[c] != us) {
        dev_.cameras[c]->SetExposureUs(us);
        exposure_set_us_[c] = us;
      }
    }
    for (int c : cams) trigger(c);
    return 0;
  });
  for (size_t k = 0; k < cams.size(); ++k) {
    const int c = cams[k];
    const CameraConfig& cc = rig_.cameras[c];
    const double timeout = times_s[k] + cc.readout_s + 1.0;
    slowest = std::max(slowest, times_s[k] + cc.readout_s);
    for (int attempt = 0;; ++attempt) {
      try {
        hw::Frame f = Device([&] { return dev_.cameras[c]->Grab(timeout); });
        shots[k] = {f.image, f.settings.exposure_us * 1e-6, f.settings.gain, f.timestamp_s};
        *retries += f.retries;
        sum_.late_frames += f.late;
        break;
      } catch (const TimeoutError& e) {
        if (attempt >= options_.camera_retries) throw;
        spdlog::warn("{}; triggering camera {} again ({} of {})", e.what(), cc.id, attempt + 1,
                     options_.camera_retries);
        ++*retries;
        *device_s += timeout;
        Device([&] {
          trigger(c);
          return 0;
        });
      }
    }
    if (on_shot) on_shot(k, shots[k]);
  }
  *device_s += slowest;
  return shots;
}

void Capturer::MeasureResponse() {
  const int C = int(rig_.cameras.size());
  responses_.assign(C, {});
  std::vector<bool> have(C, false);
  int found = 0;
  for (const auto& l : journal_->lines())
    if (l.value("type", "") == "response")
      for (int c = 0; c < C; ++c)
        if (l.value("camera", "") == rig_.cameras[c].id && !have[c]) {
          const fs::path p = scan_root_ / l["file"].get<std::string>();
          responses_[c] = ResponseFromJson(ReadFile(p), p.string());
          have[c] = true;
          ++found;
        }
  if (found == C) return;
  // Dark frame, lamps off, then the dense bracket of the object under every lamp, at table
  // step 0 and the first arm position.
  double model = 0;
  int retries = 0;
  Place(hw::TableContent::kObject);
  MoveAxis(dev_.turntable.get(), rig_.turntable, &table_deg_, 0.0, &model);
  if (rig_.lamp_arm)
    MoveAxis(dev_.lamp_arm.get(), *rig_.lamp_arm, &arm_deg_, rig_.ArmDeg(0), &model);
  SetLamps(std::vector<bool>(rig_.lamps.size(), false), false);
  std::vector<int> all(C);
  for (int c = 0; c < C; ++c) all[c] = c;
  std::vector<double> tmin(C);
  for (int c = 0; c < C; ++c) tmin[c] = rig_.cameras[c].exposure_min_us * 1e-6;
  const std::vector<CameraShot> dark = Round(all, tmin, &retries, &model);
  SetLamps(std::vector<bool>(rig_.lamps.size(), true), false);
  std::vector<Bracket> dense(C);
  for (double t : plan_.response_exposures_s) {
    std::vector<double> times(C, t);
    const auto shots = Round(all, times, &retries, &model);
    for (int c = 0; c < C; ++c) {
      dense[c].images.push_back(shots[c].image);
      dense[c].exposure_s.push_back(shots[c].exposure_s);
    }
  }
  SetLamps(std::vector<bool>(rig_.lamps.size(), false), false);
  times_.device_model_s += model;
  sum_.retries += retries;  // the response's exposures are camera exposures too
  response_frames_ = std::make_unique<ResponseFrames>();
  response_frames_->have = have;
  response_frames_->dense = std::move(dense);
  for (const auto& d : dark) response_frames_->dark.push_back(d.image);
}

void Capturer::RecoverResponses() {
  if (!response_frames_) return;  // every curve came from the journal
  const int C = int(rig_.cameras.size());
  const std::vector<bool>& have = response_frames_->have;
  const std::vector<Bracket>& dense = response_frames_->dense;
  std::vector<HdrOptions> hdr_options(C);
  ParallelFor(C, [&](int64_t c) {
    if (have[c]) return;  // journaled before an interruption; the frames were the same
    HdrOptions& ho = hdr_options[c];
    ho.saturation_level = SaturationLevel(rig_.cameras[c]);
    ho.black_level = std::min(MedianLevel(response_frames_->dark[c]), ho.saturation_level - 8);
    ho.samples = 1000;
    responses_[c] = RecoverResponse({dense[c]}, ho);
  });
  for (int c = 0; c < C; ++c) {
    if (have[c]) continue;
    const HdrOptions& ho = hdr_options[c];
    const std::string file = layout::Response(rig_.cameras[c].id);
    WriteFileAtomic(scan_root_ / file, ResponseToJson(responses_[c]));
    std::vector<double> us;
    for (double t : dense[c].exposure_s) us.push_back(t * 1e6);
    journal_->Append({{"type", "response"},
                      {"camera", rig_.cameras[c].id},
                      {"file", file},
                      {"black_level", ho.black_level},
                      {"exposures_us", us}});
  }
  response_frames_.reset();
}

Grabbed Capturer::GrabUnit(int index, const CaptureUnit& u) {
  const int C = int(rig_.cameras.size());
  Grabbed g;
  g.index = index;
  g.unit = u;
  g.start_wall = WallNow();
  g.brackets.resize(C);
  g.raw.resize(C);
  g.taken.assign(C, 0);
  g.kept.assign(C, 0);
  Place(ContentOf(u.kind));
  MoveAxis(dev_.turntable.get(), rig_.turntable, &table_deg_, rig_.turntable.AngleDeg(u.step),
           &g.device_s);
  if (rig_.lamp_arm && u.arm_position >= 0)
    MoveAxis(dev_.lamp_arm.get(), *rig_.lamp_arm, &arm_deg_, rig_.ArmDeg(u.arm_position),
             &g.device_s);
  const int L = int(rig_.lamps.size());
  const bool backlit = u.kind == UnitKind::kBacklight || u.kind == UnitKind::kObjectBacklit;
  std::vector<bool> on(L, !backlit && u.lamp < 0);
  if (u.lamp >= 0) on[u.lamp] = true;
  SetLamps(on, backlit);

  // A kept raw frame goes to the raw writer at once, so it is written while the unit's later
  // exposures are taken; the unit's journal line waits for it (WriteUnit).
  auto keep_raw = [&](int c, const CameraShot& s) {
    if (!options_.keep_raw) return;
    const std::string file = layout::RawFrame(Stem(rig_, u, c), int(g.raw[c].size()));
    raw_writer_->Post(index, scan_root_ / file, s.image,
                      json{{"exposure_us", s.exposure_s * 1e6},
                           {"gain", s.gain},
                           {"timestamp_s", s.timestamp_s},
                           {"device", rig_.cameras[c].id}}
                          .dump());
    g.raw[c].push_back(file);
  };
  if (options_.bracket == BracketMode::kFixed) {
    std::vector<int> all(C);
    for (int c = 0; c < C; ++c) all[c] = c;
    for (double t : options_.FixedExposures()) {
      const auto shots = Round(all, std::vector<double>(C, t), &g.retries, &g.device_s);
      for (int c = 0; c < C; ++c) {
        g.brackets[c].images.push_back(shots[c].image);
        g.brackets[c].exposure_s.push_back(shots[c].exposure_s);
        ++g.taken[c];
        ++g.kept[c];
        keep_raw(c, shots[c]);
      }
    }
  } else {
    std::vector<AdaptiveBracket> ab;
    for (int c = 0; c < C; ++c) {
      AdaptiveLimits lim;
      lim.min_s = rig_.cameras[c].exposure_min_us * 1e-6;
      lim.max_s = rig_.cameras[c].exposure_max_us * 1e-6;
      lim.max_exposures = options_.max_exposures;
      lim.meter_s = options_.meter_us * 1e-6;
      lim.dynamic_range = options_.dynamic_range;
      lim.well_weight = options_.well_weight;
      ab.emplace_back(responses_[c], lim);
    }
    for (;;) {
      std::vector<int> cams;
      std::vector<double> times;
      for (int c = 0; c < C; ++c)
        if (ab[c].Next() > 0) cams.push_back(c), times.push_back(ab[c].Next());
      if (cams.empty()) break;
      // Each camera's decision is its own: a thread per camera takes its frame as soon as it is
      // grabbed, while the other cameras' frames still arrive; what is left after the round's
      // last grab is analysis time.
      std::vector<std::exception_ptr> errors(cams.size());
      std::vector<std::thread> analysis;
      analysis.reserve(cams.size());
      struct Join {
        std::vector<std::thread>* threads;
        ~Join() {
          for (auto& t : *threads)
            if (t.joinable()) t.join();
        }
      } join{&analysis};
      Round(cams, times, &g.retries, &g.device_s, [&](size_t k, const CameraShot& shot) {
        analysis.emplace_back([&, k, shot] {
          try {
            const int c = cams[k];
            ++g.taken[c];
            if (ab[c].Add(shot.image, shot.exposure_s)) keep_raw(c, shot);
          } catch (...) {
            errors[k] = std::current_exception();
          }
        });
      });
      const double t0 = WallNow();
      for (auto& t : analysis) t.join();
      times_.analysis_s += WallNow() - t0;
      for (const auto& e : errors)
        if (e) std::rethrow_exception(e);
    }
    for (int c = 0; c < C; ++c) {
      g.brackets[c] = ab[c].Kept();
      g.kept[c] = int(g.brackets[c].images.size());
      // A bracket needs two exposures to merge; an image well exposed in one frame gets the
      // frame again (the merge is then the single exposure through the response).
      if (g.brackets[c].images.size() == 1) {
        g.brackets[c].images.push_back(g.brackets[c].images[0]);
        g.brackets[c].exposure_s.push_back(g.brackets[c].exposure_s[0]);
      }
      if (g.brackets[c].images.empty())
        throw RuntimeError(
            fmt::format("camera {}: no exposure of unit {} was usable", rig_.cameras[c].id, index));
    }
  }
  return g;
}

void Capturer::MergeLoop() {
  try {
    // A fixed bracket needs the curves only here: they are recovered while the devices take the
    // first units.
    if (!recover_on_control_thread_) {
      const double t0 = WallNow();
      RecoverResponses();
      times_.merge_busy_s += WallNow() - t0;
    }
    while (auto g = grabbed_->Pop()) {
      const double t0 = WallNow();
      Merged m;
      m.hdr.reserve(g->brackets.size());
      for (size_t c = 0; c < g->brackets.size(); ++c)
        m.hdr.push_back(MergeHdr(g->brackets[c], responses_[c]));
      m.g = std::move(*g);
      times_.merge_busy_s += WallNow() - t0;
      if (!merged_->Push(std::move(m))) break;
    }
    merged_->Close();
  } catch (...) {
    {
      std::lock_guard l(error_mu_);
      if (!pipeline_error_) pipeline_error_ = std::current_exception();
    }
    abort_ = true;
    merged_->Close();
    grabbed_->Abort();
  }
}

uint64_t Capturer::UnitBytes(const CaptureUnit&) const {
  uint64_t b = 0;
  for (const auto& c : rig_.cameras) {
    const uint64_t px = uint64_t(c.intrinsics.width) * uint64_t(c.intrinsics.height);
    b += px * 6 + px;  // half RGB, flags at most
    if (options_.keep_raw) b += px * 6 * uint64_t(options_.max_exposures + 4);
  }
  return b;
}

void Capturer::WriteUnit(Merged& m) {
  const uint64_t need = UnitBytes(m.g.unit) + kDiskReserve;
  const uint64_t free = FreeBytes();
  if (free < need)
    throw RuntimeError(fmt::format("the disk of {} is almost full ({} free, a unit needs {})",
                                   scan_root_.string(), Bytes(double(free)), Bytes(double(need))));
  const CaptureUnit& u = m.g.unit;
  const int C = int(m.hdr.size());
  std::vector<std::string> stems(C);
  std::vector<std::vector<double>> us(C);
  for (int c = 0; c < C; ++c) {
    stems[c] = Stem(rig_, u, c);
    us[c].resize(m.g.kept[c]);
    for (int k = 0; k < m.g.kept[c]; ++k) us[c][k] = m.g.brackets[c].exposure_s[k] * 1e6;
    fs::create_directories((scan_root_ / stems[c]).parent_path());
  }
  // The cameras' images are encoded and written side by side.
  ParallelFor(C, [&](int64_t c) {
    Image& img = m.hdr[c].radiance;
    img.metadata["camera"] = rig_.cameras[c].id;
    img.metadata["unit"] = UnitKindName(u.kind);
    img.metadata["exposures_us"] = json(us[c]).dump();
    // PIZ: captured images carry sensor noise, on which it beats ZIP in size and time.
    WriteExr(scan_root_ / layout::Exr(stems[c]), img, ExrPixelType::kHalf, ExrCompression::kPiz);
    if (m.hdr[c].saturated_pixels + m.hdr[c].black_pixels > 0)
      WritePng(scan_root_ / layout::FlagsPng(stems[c]), m.hdr[c].flags);
  });
  raw_writer_->Wait(m.g.index);
  json files = json::array(), exposures = json::object(), taken = json::object();
  int64_t saturated = 0, black = 0;
  for (int c = 0; c < C; ++c) {
    const CameraConfig& cc = rig_.cameras[c];
    files.push_back(layout::Exr(stems[c]));
    if (m.hdr[c].saturated_pixels + m.hdr[c].black_pixels > 0)
      files.push_back(layout::FlagsPng(stems[c]));
    for (const std::string& raw : m.g.raw[c]) files.push_back(raw);
    exposures[cc.id] = us[c];
    taken[cc.id] = m.g.taken[c];
    saturated += m.hdr[c].saturated_pixels;
    black += m.hdr[c].black_pixels;
  }
  journal_->Append({{"type", "unit"},
                    {"unit", m.g.index},
                    {"kind", UnitKindName(u.kind)},
                    {"step", u.step},
                    {"arm", u.arm_position},
                    {"lamp", u.lamp},
                    {"files", files},
                    {"exposures_us", exposures},
                    {"taken", taken},
                    {"saturated", saturated},
                    {"black", black},
                    {"retries", m.g.retries},
                    {"device_s", m.g.device_s},
                    {"wall_s", WallNow() - m.g.start_wall}});
  ++sum_.units_written;
  for (int t : m.g.taken) sum_.exposures_taken += t;
  for (int k : m.g.kept) sum_.exposures_kept += k;
  sum_.exposures_fixed += int64_t(options_.FixedExposures().size() * m.hdr.size());
  sum_.retries += m.g.retries;
  sum_.saturated_pixels += saturated;
  sum_.black_pixels += black;
  if (progress_) progress_->Advance();
}

void Capturer::WriteLoop() {
  try {
    while (auto m = merged_->Pop()) {
      const double t0 = WallNow();
      WriteUnit(*m);
      times_.write_busy_s += WallNow() - t0;
    }
  } catch (...) {
    {
      std::lock_guard l(error_mu_);
      if (!pipeline_error_) pipeline_error_ = std::current_exception();
    }
    abort_ = true;
    merged_->Abort();
    grabbed_->Abort();
  }
}

void Capturer::Shutdown() noexcept {
  if (dev_.lamps)
    Device([&] {
      dev_.lamps->AllOff();
      return 0;
    });
  for (hw::StepperAxis* a : {dev_.turntable.get(), dev_.lamp_arm.get()}) {
    if (!a) continue;
    try {
      Device([&] {
        a->Deenergize();
        return 0;
      });
    } catch (const std::exception& e) {
      spdlog::warn("cannot de-energize axis {}: {}", a->id(), e.what());
    }
  }
  for (auto& cam : dev_.cameras) {
    try {
      Device([&] {
        cam->StopAcquisition();
        return 0;
      });
    } catch (const std::exception& e) {
      spdlog::warn("cannot stop camera {}: {}", cam->Info().id, e.what());
    }
  }
}

void Capturer::StartDevices() {
  for (size_t c = 0; c < dev_.cameras.size(); ++c) {
    auto& cam = dev_.cameras[c];
    Device([&] {
      cam->SetPixelFormat(rig_.cameras[c].pixel_format);
      cam->SetRegion({0, 0, rig_.cameras[c].intrinsics.width, rig_.cameras[c].intrinsics.height});
      cam->SetTriggerMode(dev_.triggers[c] ? hw::TriggerMode::kHardware
                                           : hw::TriggerMode::kSoftware);
      cam->StartAcquisition();
      return 0;
    });
  }
  exposure_set_us_.assign(dev_.cameras.size(), -1);
  for (hw::StepperAxis* a : {dev_.turntable.get(), dev_.lamp_arm.get()})
    if (a)
      Device([&] {
        a->Energize();
        return 0;
      });
  HomeAxes();
  MeasureResponse();
  recover_on_control_thread_ = options_.bracket != BracketMode::kFixed;
  if (recover_on_control_thread_) RecoverResponses();
}

void Capturer::GrabPending(const std::vector<int>& pending) {
  for (int i : pending) {
    if (abort_) break;
    if (req_.stop && req_.stop->load()) {
      sum_.interrupted = true;
      break;
    }
    const CaptureUnit& u = plan_.units[i];
    if (progress_)
      progress_->SetNote(u.lamp >= 0
                             ? fmt::format("{} step {} arm {} lamp {}", UnitKindName(u.kind),
                                           u.step, u.arm_position, u.lamp)
                             : fmt::format("{} step {}", UnitKindName(u.kind), u.step));
    Grabbed g = GrabUnit(i, u);
    times_.device_model_s += g.device_s;
    const double t0 = WallNow();
    const bool pushed = grabbed_->Push(std::move(g));
    times_.queue_wait_s += WallNow() - t0;
    if (!pushed) break;
  }
}

void Capturer::SummarizeTimes(double start, double tail_start, double tail_device_start) {
  const double end = WallNow();
  sum_.wall_s = end - start;
  sum_.device_call_s = times_.device_call_s;
  sum_.device_model_s = times_.device_model_s;
  sum_.software_s = sum_.wall_s - sum_.device_call_s;
  sum_.analysis_s = times_.analysis_s;
  sum_.queue_wait_s = times_.queue_wait_s;
  sum_.tail_s = (end - tail_start) - (times_.device_call_s - tail_device_start);
  sum_.control_other_s =
      sum_.software_s - sum_.setup_s - sum_.analysis_s - sum_.queue_wait_s - sum_.tail_s;
  sum_.merge_busy_s = times_.merge_busy_s;
  sum_.write_busy_s = times_.write_busy_s;
}

CaptureSummary Capturer::Run() {
  if (!req_.registry || !req_.clock)
    throw InputError("<request>", "", "expected devices and a clock");
  OpenScan();
  std::vector<int> pending;
  for (int i = 0; i < int(plan_.units.size()); ++i)
    if (!done_.count(i)) pending.push_back(i);
  sum_.units_total = int64_t(plan_.units.size());
  sum_.units_resumed = sum_.units_total - int64_t(pending.size());
  StageRecord record = scan_->BeginStage("acquire", OptionsToJson(options_), {layout::kRig});
  // A finished capture resumed again has nothing to do: no device is opened and its record,
  // with the capture's own time, stays as it was.
  if (pending.empty() && scan_->IsUpToDate(record, /*same_tool=*/false)) {
    if (scan_->UpgradeOutputs("acquire", CaptureOutputs()))
      spdlog::info("{}: the capture's record is rewritten in scan format {}", scan_root_.string(),
                   kScanFormatVersion);
    return sum_;
  }

  dev_ = hw::OpenRig(rig_, *req_.registry, req_.clock);
  const double start = WallNow();
  std::exception_ptr control_error;
  try {
    StartDevices();
  } catch (...) {
    control_error = std::current_exception();
  }
  sum_.setup_s = (WallNow() - start) - times_.device_call_s;

  raw_writer_ = std::make_unique<RawWriter>();
  grabbed_ = std::make_unique<BoundedQueue<Grabbed>>(options_.queue_depth);
  merged_ = std::make_unique<BoundedQueue<Merged>>(options_.queue_depth);
  if (req_.show_progress && !pending.empty())
    progress_ = std::make_unique<Progress>("acquire", int64_t(pending.size()));
  std::thread merger([this] { MergeLoop(); });
  std::thread writer([this] { WriteLoop(); });
  if (!control_error) {
    try {
      GrabPending(pending);
    } catch (...) {
      control_error = std::current_exception();
    }
  }
  const double tail_start = WallNow(), tail_device_start = times_.device_call_s;
  grabbed_->Close();
  merger.join();
  writer.join();
  raw_writer_->Close();
  Shutdown();
  if (progress_) progress_->Finish();
  SummarizeTimes(start, tail_start, tail_device_start);

  const std::exception_ptr error = pipeline_error_ ? pipeline_error_ : control_error;
  const int64_t done = sum_.units_resumed + sum_.units_written;
  const std::string hint = fmt::format("; {} of {} units are in the journal; resume with: {}", done,
                                       sum_.units_total, ResumeCommand(scan_root_));
  if (error) {
    try {
      std::rethrow_exception(error);
    } catch (const InputError&) {
      throw;
    } catch (const DeviceError& e) {
      throw DeviceError(e.device(), e.detail() + hint);
    } catch (const std::exception& e) {
      throw RuntimeError(e.what() + hint);
    }
  }
  if (sum_.interrupted) {
    spdlog::warn("stopped on request{}", hint);
    return sum_;
  }
  scan_->FinishStage(record, CaptureOutputs());
  return sum_;
}

// The stop flag and the lamp bank's SIGINT handler, which a second Ctrl-C hands over to.
std::atomic<bool> g_stop{false};
struct sigaction g_previous_sigint = {};

extern "C" void OnInterrupt(int sig) {
  if (!g_stop.load()) {
    g_stop.store(true);
    return;
  }
  if (g_previous_sigint.sa_handler != SIG_DFL && g_previous_sigint.sa_handler != SIG_IGN &&
      g_previous_sigint.sa_handler != nullptr) {
    g_previous_sigint.sa_handler(sig);
    return;
  }
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

std::vector<std::string> CaptureOutputs() {
  return {layout::kJournal, layout::kResponses, layout::kBackgrounds, layout::kTargets,
          layout::kHdr};
}

std::string CaptureSummary::Describe() const {
  std::string s = fmt::format("units: {} written, {} already done, {} in the plan\n", units_written,
                              units_resumed, units_total);
  s += fmt::format("exposures: {} taken, {} merged; a fixed bracket takes {} ({} saved)\n",
                   exposures_taken, exposures_kept, exposures_fixed,
                   exposures_fixed - exposures_taken);
  if (retries) s += fmt::format("camera retries: {}\n", retries);
  if (late_frames) s += fmt::format("late frames discarded: {}\n", late_frames);
  s += fmt::format("pixels without a usable exposure: {} saturated, {} black\n", saturated_pixels,
                   black_pixels);
  s += fmt::format(
      "time: {:.2f} s wall, {:.2f} s in device calls; device time (timing model) {:.2f} s; "
      "software {:.3f} s = {:.2f}% of the device time\n",
      wall_s, device_call_s, device_model_s, software_s,
      device_model_s > 0 ? 100 * software_s / device_model_s : 0.0);
  s += fmt::format(
      "software time: setup {:.3f} s, bracket analysis {:.3f} s, waiting on the queue {:.3f} s, "
      "tail {:.3f} s, other {:.3f} s; merge thread busy {:.2f} s, writer busy {:.2f} s\n",
      setup_s, analysis_s, queue_wait_s, tail_s, control_other_s, merge_busy_s, write_busy_s);
  return s;
}

CaptureSummary Capture(const CaptureRequest& request) {
  Capturer c(request);
  return c.Run();
}

std::string ResumeCommand(const fs::path& scan) {
  return fmt::format("srf acquire --resume {}", scan.string());
}

const std::atomic<bool>* InstallStopOnInterrupt() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction sa = {};
    sa.sa_handler = OnInterrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &g_previous_sigint);
  });
  return &g_stop;
}

}  // namespace srf::acquire

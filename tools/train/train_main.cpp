// msvs-train: trains the paper's denoising autoencoder (or a gradient autoencoder) on the synthetic
// 20/5/5 split plus any cube files given, and exports the encoder in msvs' weights format.
// Host-only; links LibTorch (Debian's libtorch-dev).
#include <torch/torch.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "model.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/fusion/weights.hpp"

namespace fs = std::filesystem;
using namespace msvs;
using namespace msvs::train;

namespace {

torch::Tensor to_tensor(const Cube& c) {
  return torch::from_blob(const_cast<float*>(c.data()), {1, c.bands(), c.height(), c.width()}, torch::kFloat32).clone();
}

// Channel-wise 7-tap derivative (ViSP's filter, as fusion/gradient.hpp), along x or y.
torch::Tensor derivative(const torch::Tensor& x, bool along_x) {
  const int64_t C = x.size(1);
  const float k[7] = {-112.F / 8418, -913.F / 8418, -2047.F / 8418, 0.F, 2047.F / 8418, 913.F / 8418, 112.F / 8418};
  auto w = torch::from_blob(const_cast<float*>(k), {7}, torch::kFloat32).clone();
  w = along_x ? w.view({1, 1, 1, 7}) : w.view({1, 1, 7, 1});
  w = w.repeat({C, 1, 1, 1});
  return torch::conv2d(x, w, {}, 1, along_x ? torch::IntArrayRef{0, 3} : torch::IntArrayRef{3, 0}, 1, C);
}

EncoderWeights export_encoder(Encoder& enc, EncoderKind kind, int C, int W, int L) {
  EncoderWeights w;
  w.kind = kind;
  w.channels = C;
  w.width = W;
  w.blocks = L;
  w.in_mean.assign(static_cast<std::size_t>(C), 0.0F);
  w.in_scale.assign(static_cast<std::size_t>(C), 1.0F);
  for (const auto& p : enc->named_parameters()) {
    auto t = p.value().detach().contiguous().to(torch::kFloat32);
    Tensor out;
    for (auto d : t.sizes()) out.shape.push_back(static_cast<std::uint32_t>(d));
    out.data.assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    w.tensors[p.key()] = std::move(out);
  }
  return w;
}

bool load_encoder(Encoder& enc, const EncoderWeights& w) {
  torch::NoGradGuard g;
  for (auto& p : enc->named_parameters()) {
    const auto it = w.tensors.find(p.key());
    if (it == w.tensors.end()) return false;
    p.value().copy_(torch::from_blob(const_cast<float*>(it->second.data.data()), p.value().sizes(), torch::kFloat32));
  }
  return true;
}

Result<EncoderWeights> read_weights_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return bad_input(path + ": cannot open");
  std::vector<std::uint8_t> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return parse_weights(b, path);
}

std::string eta(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  return b;
}

// The command line.
struct TrainOptions {
  std::string kind_s = "image";
  EncoderKind kind = EncoderKind::kImage;
  int W = 16;
  int L = 4;
  int epochs = 100;
  int crop = 64;
  int crops_per_image = 1;
  int size = 512;
  double lr = 5e-4;
  double sigma = 0.3;
  double drop_path = 0.1;
  std::uint64_t seed = 1;
  int threads = 2;
  std::string out = "model.msvsw";
  std::string checkpoint;
  bool resume = false;
  std::string image_weights;
  std::string golden;
  std::vector<std::string> extra;
  bool illum_augment = false;
  double consistency = 0;
};

void add_options(CLI::App& app, TrainOptions& o) {
  app.add_option("--kind", o.kind_s, "image | gradx | grady")->check(CLI::IsMember({"image", "gradx", "grady"}));
  app.add_option("--width", o.W, "Encoder width W");
  app.add_option("--blocks", o.L, "ConvNeXt blocks L");
  app.add_option("--epochs", o.epochs);
  app.add_option("--crop", o.crop, "Random crop side (the net is fully convolutional)");
  app.add_option("--crops-per-image", o.crops_per_image);
  app.add_option("--size", o.size, "Synthetic scene side");
  app.add_option("--lr", o.lr, "AdamW learning rate");
  app.add_option("--sigma", o.sigma, "Training noise standard deviation");
  app.add_option("--drop-path", o.drop_path, "Stochastic depth rate of the last block");
  app.add_option("--seed", o.seed);
  app.add_option("--threads", o.threads);
  app.add_option("--out", o.out, "Weights file (msvs format)");
  app.add_option("--checkpoint", o.checkpoint, "Checkpoint prefix (saved every epoch)");
  app.add_flag("--resume", o.resume, "Resume from --checkpoint");
  app.add_option("--image-weights", o.image_weights, "Image encoder, to calibrate a gradient encoder against");
  app.add_option("--golden", o.golden, "Also write golden vectors (input, LibTorch output) to this file");
  app.add_option("--data", o.extra, "Extra cube files for training");
  app.add_flag("--illum-augment", o.illum_augment,
               "Each crop under a random light: 4000-10000 K, exposure x0.5-x2, a soft shadow in half of them");
  app.add_option("--consistency", o.consistency,
                 "With --illum-augment: weight of the MSE between the standardised fused images of a crop "
                 "under two lights")
      ->check(CLI::NonNegativeNumber);
}

// --illum-augment: a random light (msvs/drivers/illumination.hpp) as a per-pixel, per-band factor
// over a crop seen face-on: colour temperature 4000-10000 K, exposure 0.5-2 (log-uniform), sky
// 10-30 % of the light, and in half of the crops a soft shadow over up to 40 % at a random angle.
torch::Tensor light_field(std::mt19937_64& g, int C, int h, int w) {
  std::uniform_real_distribution<double> u(0, 1);
  Illumination il;
  il.cct_k = 4000 + 6000 * u(g);
  il.exposure = 0.5 * std::pow(4.0, u(g));
  il.sky_fraction = 0.1 + 0.2 * u(g);
  if (u(g) < 0.5) {
    il.shadow_coverage = 0.4 * u(g);
    il.shadow_angle_deg = 360 * u(g);
    il.shadow_softness_m = 0.02 + 0.1 * u(g);
  }
  Cube ones(C, w, h);
  ones.band_info() = toucan_bands();
  std::fill(ones.data(), ones.data() + ones.size(), 1.0F);
  illuminate(ones, il);
  return to_tensor(ones);
}

// The synthetic split's training and validation scenes, plus the extra cube files (training).
Status load_data(const TrainOptions& o, std::vector<torch::Tensor>& train_set, std::vector<torch::Tensor>& val_set) {
  const auto split = dataset_split(o.size);
  for (const auto& s : split.train) train_set.push_back(to_tensor(generate_scene(s).value()));
  for (const auto& s : split.validation) val_set.push_back(to_tensor(generate_scene(s).value()));
  for (const auto& f : o.extra) {
    auto c = read_cube(f);
    if (!c) return c.error();
    if (c->bands() != 10) return bad_input(f + " has " + std::to_string(c->bands()) + " bands, the model takes 10");
    train_set.push_back(to_tensor(c.value()));
  }
  return ok_status();
}

// The autoencoder under training, its optimiser, and the best encoder so far (by validation).
struct Trainer {
  const TrainOptions& o;
  int C;
  Encoder enc;
  Decoder dec;
  torch::optim::AdamW opt;
  std::mt19937_64 rng;
  std::mt19937_64 light_rng;  // --illum-augment's lights
  int start_epoch = 0;
  double best_val = 1e30;
  std::vector<std::uint8_t> best_bytes;
  std::chrono::steady_clock::time_point t0;

  static std::vector<torch::Tensor> init_params(Encoder& e, Decoder& d) {
    init_weights(*e);
    init_weights(*d);
    std::vector<torch::Tensor> params = e->parameters();
    for (auto& p : d->parameters()) params.push_back(p);
    return params;
  }
  Trainer(const TrainOptions& opts, int channels)
      : o(opts),
        C(channels),
        enc(channels, opts.W, opts.L, opts.drop_path),
        dec(channels),
        opt(init_params(enc, dec), torch::optim::AdamWOptions(opts.lr)),
        rng(opts.seed),
        light_rng(opts.seed * 7919 + 3) {}

  // Inputs and targets: the cube itself, or its channel-wise gradients (noisy -> clean).
  torch::Tensor transform(const torch::Tensor& x) const {
    if (o.kind == EncoderKind::kImage) return x;
    return derivative(x, o.kind == EncoderKind::kGradX);
  }

  void resume() {
    const std::string& ck = o.checkpoint;
    torch::load(enc, ck + ".enc.pt");
    torch::load(dec, ck + ".dec.pt");
    torch::load(opt, ck + ".opt.pt");
    std::ifstream st(ck + ".state");
    st >> start_epoch >> best_val;
    std::ifstream bb(ck + ".best.msvsw", std::ios::binary);
    best_bytes.assign(std::istreambuf_iterator<char>(bb), std::istreambuf_iterator<char>());
    std::printf("resumed at epoch %d (best validation %.6f)\n", start_epoch, best_val);
    rng.discard(static_cast<unsigned long long>(start_epoch) * 1000);
  }

  // Fixed validation crops and noise.
  std::vector<std::pair<torch::Tensor, torch::Tensor>> validation_pairs(const std::vector<torch::Tensor>& val_set) {
    std::vector<std::pair<torch::Tensor, torch::Tensor>> val;
    torch::manual_seed(o.seed + 999);
    const int64_t vs = std::min<int64_t>(96, val_set[0].size(2));
    std::mt19937_64 val_light(o.seed + 4242);
    for (const auto& v : val_set) {
      auto clean = v.slice(2, 0, vs).slice(3, v.size(3) / 2 - vs / 2, v.size(3) / 2 - vs / 2 + vs);
      // --illum-augment: validation under fixed lights of the training's distribution (seeded).
      if (o.illum_augment)
        clean = (clean *
                 light_field(val_light, static_cast<int>(clean.size(1)), static_cast<int>(vs), static_cast<int>(vs)))
                    .clamp(0, 1);
      auto noisy = clean + o.sigma * torch::randn(clean.sizes());
      val.emplace_back(transform(noisy), transform(clean));
    }
    torch::manual_seed(o.seed + static_cast<std::uint64_t>(start_epoch));
    return val;
  }

  // One epoch over shuffled random crops; returns the mean training loss.
  double train_epoch(int epoch, const std::vector<torch::Tensor>& train_set) {
    enc->train();
    dec->train();
    std::vector<std::size_t> order(train_set.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    const int steps_per_epoch = static_cast<int>(train_set.size()) * o.crops_per_image;
    double loss_sum = 0;
    int step = 0;
    for (int rep = 0; rep < o.crops_per_image; ++rep)
      for (const auto idx : order) {
        const auto& img = train_set[idx];
        const int64_t H = img.size(2);
        const int64_t Wd = img.size(3);
        const int64_t cs = std::min<int64_t>(o.crop, std::min(H, Wd));
        std::uniform_int_distribution<int64_t> dy(0, H - cs);
        std::uniform_int_distribution<int64_t> dx(0, Wd - cs);
        const int64_t y0 = dy(rng);
        const int64_t x0 = dx(rng);
        auto clean = img.slice(2, y0, y0 + cs).slice(3, x0, x0 + cs);
        torch::Tensor other;  // the same crop under a second light (the consistency term)
        if (o.illum_augment) {
          // The same light on input and target: the autoencoder reconstructs what the camera saw.
          const int c = static_cast<int>(clean.size(1)), h = static_cast<int>(cs);
          if (o.consistency > 0) other = (clean * light_field(light_rng, c, h, h)).clamp(0, 1);
          clean = (clean * light_field(light_rng, c, h, h)).clamp(0, 1);
        }
        auto noisy = clean + o.sigma * torch::randn(clean.sizes());
        auto target = transform(clean);
        auto z = enc(transform(noisy));
        auto recon = dec(z);
        auto loss = torch::mse_loss(recon, target);
        if (other.defined()) {  // the fused images should agree up to a gain and bias
          auto zb = enc(transform(other + o.sigma * torch::randn(other.sizes())));
          auto standard = [](const torch::Tensor& t) { return (t - t.mean()) / (t.std() + 1e-6); };
          loss = loss + o.consistency * torch::mse_loss(standard(z), standard(zb));
        }
        opt.zero_grad();
        loss.backward();
        opt.step();
        loss_sum += loss.item<double>();
        ++step;
        progress(epoch, step, steps_per_epoch, loss_sum / step);
      }
    return loss_sum / step;
  }

  void progress(int epoch, int step, int steps_per_epoch, double loss) const {
    const double done = (epoch - start_epoch) + static_cast<double>(step) / steps_per_epoch;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double remaining = elapsed / done * (o.epochs - start_epoch - done);
    const int bar = static_cast<int>(30.0 * (epoch + static_cast<double>(step) / steps_per_epoch) / o.epochs);
    std::printf("\repoch %3d/%d [%-30s] loss %.5f  val %.5f  ETA %s   ", epoch + 1, o.epochs,
                std::string(static_cast<std::size_t>(bar), '#').c_str(), loss, best_val < 1e29 ? best_val : 0.0,
                eta(remaining).c_str());
    std::fflush(stdout);
  }

  // Validation selects the checkpoint.
  double validate(const std::vector<std::pair<torch::Tensor, torch::Tensor>>& val) {
    enc->eval();
    dec->eval();
    double vsum = 0;
    {
      torch::NoGradGuard g;
      for (const auto& [x, y] : val) vsum += torch::mse_loss(dec(enc(x)), y).item<double>();
    }
    const double vloss = vsum / static_cast<double>(val.size());
    if (vloss < best_val) {
      best_val = vloss;
      best_bytes = serialize_weights(export_encoder(enc, o.kind, C, o.W, o.L));
    }
    return vloss;
  }

  void save_checkpoint(int epoch) {
    const std::string& ck = o.checkpoint;
    torch::save(enc, ck + ".enc.pt");
    torch::save(dec, ck + ".dec.pt");
    torch::save(opt, ck + ".opt.pt");
    std::ofstream(ck + ".state") << epoch + 1 << " " << best_val << "\n";
    std::ofstream(ck + ".best.msvsw", std::ios::binary)
        .write(reinterpret_cast<const char*>(best_bytes.data()), static_cast<std::streamsize>(best_bytes.size()));
  }

  double seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
};

// Image encoder: map the 1st..99th percentile of I_Z over the training scenes to [0, 1].
void normalise_image_output(Encoder& best, const std::vector<torch::Tensor>& train_set, EncoderWeights& w) {
  std::vector<float> all;
  for (const auto& x : train_set) {
    auto z = best(x).flatten();
    auto idx = torch::randperm(z.numel()).slice(0, 0, 20000);
    auto s = z.index_select(0, idx).contiguous();
    all.insert(all.end(), s.data_ptr<float>(), s.data_ptr<float>() + s.numel());
  }
  std::sort(all.begin(), all.end());
  const float p1 = all[all.size() / 100];
  const float p99 = all[all.size() * 99 / 100];
  w.out_offset = p1;
  w.out_scale = 1.0F / (p99 - p1);
}

// Gradient encoder, by least squares: the gradient of the fused image (the image encoder's, or the
// band mean's) ~ a * z + b.
Status calibrate_gradient_output(const Trainer& T, Encoder& best, const std::vector<torch::Tensor>& train_set,
                                 EncoderWeights& w) {
  Encoder img(T.C, 1, 1, 0.0);
  EncoderWeights iw;
  bool have_img = false;
  if (!T.o.image_weights.empty()) {
    auto r = read_weights_file(T.o.image_weights);
    if (!r) return r.error();
    iw = r.value();
    img = Encoder(T.C, iw.width, iw.blocks, 0.0);
    have_img = load_encoder(img, iw);
    img->eval();
  }
  double szz = 0, sz = 0, szt = 0, st = 0, n = 0;
  for (const auto& x : train_set) {
    auto fused = have_img ? (img(x) - iw.out_offset) * iw.out_scale : x.mean(1, true);
    auto t = derivative(fused, T.o.kind == EncoderKind::kGradX).flatten();
    auto z = best(T.transform(x)).flatten();
    szz += (z * z).sum().item<double>();
    sz += z.sum().item<double>();
    szt += (z * t).sum().item<double>();
    st += t.sum().item<double>();
    n += static_cast<double>(z.numel());
  }
  const double a = (n * szt - sz * st) / (n * szz - sz * sz);
  const double b = (st - a * sz) / n;
  w.out_scale = static_cast<float>(a);
  w.out_offset = static_cast<float>(-b / a);
  return ok_status();
}

// A small deterministic input and LibTorch's raw encoder output, for machines without LibTorch.
void write_golden(const Trainer& T, Encoder& best, const torch::Tensor& scene) {
  const int gh = 20;
  const int gw = 24;
  const int64_t gy0 = std::min<int64_t>(100, scene.size(2) - gh);
  const int64_t gx0 = std::min<int64_t>(200, scene.size(3) - gw);
  auto x = scene.slice(2, gy0, gy0 + gh).slice(3, gx0, gx0 + gw).contiguous();
  x = T.transform(x).contiguous();
  auto z = best(x).contiguous();
  std::ofstream f(T.o.golden, std::ios::binary);
  f.write("MSVSGOLD", 8);
  const std::uint32_t dims[3] = {static_cast<std::uint32_t>(T.C), gh, gw};
  f.write(reinterpret_cast<const char*>(dims), sizeof dims);
  f.write(reinterpret_cast<const char*>(x.data_ptr<float>()), static_cast<std::streamsize>(4 * x.numel()));
  f.write(reinterpret_cast<const char*>(z.data_ptr<float>()), static_cast<std::streamsize>(4 * z.numel()));
  std::printf("wrote golden vectors %s\n", T.o.golden.c_str());
}

// The selected encoder with its output normalisation, written to --out (and the golden vectors).
int finish(const Trainer& T, const std::vector<torch::Tensor>& train_set) {
  auto sel = parse_weights(T.best_bytes, "best checkpoint");
  if (!sel) {
    std::fprintf(stderr, "msvs-train: %s\n", sel.error().message.c_str());
    return 3;
  }
  EncoderWeights w = sel.value();
  Encoder best(T.C, T.o.W, T.o.L, 0.0);
  load_encoder(best, w);
  best->eval();
  torch::NoGradGuard g;
  if (T.o.kind == EncoderKind::kImage) {
    normalise_image_output(best, train_set, w);
  } else if (auto st = calibrate_gradient_output(T, best, train_set, w); !st) {
    std::fprintf(stderr, "msvs-train: %s\n", st.error().message.c_str());
    return 2;
  }
  const auto bytes = serialize_weights(w);
  std::ofstream(T.o.out, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  std::printf("wrote %s: kind %s, C=%d W=%d L=%d, best validation MSE %.6f, output offset %.6g scale %.6g, %.0f s\n",
              T.o.out.c_str(), T.o.kind_s.c_str(), T.C, T.o.W, T.o.L, T.best_val, static_cast<double>(w.out_offset),
              static_cast<double>(w.out_scale), T.seconds());
  if (!T.o.golden.empty()) write_golden(T, best, train_set[0]);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"msvs-train: self-supervised denoising autoencoder for multispectral fusion", "msvs-train"};
  TrainOptions o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);
  o.kind = o.kind_s == "image" ? EncoderKind::kImage : o.kind_s == "gradx" ? EncoderKind::kGradX : EncoderKind::kGradY;
  torch::manual_seed(o.seed);
  torch::set_num_threads(o.threads);

  std::vector<torch::Tensor> train_set, val_set;
  if (auto st = load_data(o, train_set, val_set); !st) {
    std::fprintf(stderr, "msvs-train: %s\n", st.error().message.c_str());
    return 2;
  }
  Trainer T(o, static_cast<int>(train_set[0].size(1)));
  if (o.resume && !o.checkpoint.empty() && fs::exists(o.checkpoint + ".enc.pt")) T.resume();
  const auto val = T.validation_pairs(val_set);
  T.t0 = std::chrono::steady_clock::now();
  for (int epoch = T.start_epoch; epoch < o.epochs; ++epoch) {
    const double train_loss = T.train_epoch(epoch, train_set);
    const double vloss = T.validate(val);
    std::printf("\repoch %3d/%d  train %.5f  val %.5f  best %.5f  (%.0f s)%20s\n", epoch + 1, o.epochs, train_loss,
                vloss, T.best_val, T.seconds(), "");
    if (!o.checkpoint.empty()) T.save_checkpoint(epoch);
  }
  return finish(T, train_set);
}

// `msvs-lab bench lookat [--shard K/N] [--quick] --out DIR` and `msvs-lab bench merge DIR... --out
// DIR`: the look-at benchmark (docs/bench-lookat.md). Every run is one `msvs sim` command
// (lookat_starts.hpp's starts, --size 234x234 --focal-px 570 --plane-distance 0.6, --perturb SEED
// for the perturbed condition); a shard runs the runs whose index is K-1 modulo N, and the merge of
// the shards is the sequential run's results.json (timings aside) and its report.
#pragma once

#include <string>
#include <vector>

namespace msvs::lab {

struct LookatOptions {
  std::string out;
  std::string shard = "1/1";  // K/N
  bool quick = false;         // a slice: every 21st start of each set (24, every family), the same plan otherwise
  int starts = 0;             // 0: all (quick: 25); else the first N of the slice, for tests
  int jobs = 1, threads = 1;
  bool quiet = false;
  int max_iters = 1500;
  std::vector<int> rolls{120, 180};
  std::vector<std::string> conditions{"clean", "perturbed"};
  std::vector<std::string> methods{"lb", "ps", "mean", "pca", "snr"};
  bool peers = true;  // msvs' DVS law alone and ViSP 3.5 on the clean +-120 set
  int only = -1;      // >= 0: this run of the plan alone (a failure's repeat)
};

int run_lookat(const LookatOptions& o);
int run_lookat_merge(const std::vector<std::string>& dirs, const std::string& out);
// DIR/report.md from DIR/results.json.
int run_lookat_report(const std::string& dir);
// The committed start sets (docs/bench-lookat/starts-120.csv, starts-180.csv) into DIR.
int write_lookat_starts(const std::string& dir);

}  // namespace msvs::lab

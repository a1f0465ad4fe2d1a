// generate_dataset: HDF5 datasets for the learning tools (no ROS master needed).
//   rosrun panda_bullet_sim generate_dataset --kind perception|dynamics --out FILE.h5
//       [--domain plain|real] [--count N] [--seed S] [--jobs J] [--steps T] [--no-images]
//       [--shard-size K] [--length-min M] [--length-max M] [--params FILE] [--set key=value]...
//       [--real-without arm,distractors,texture,colours,light,shadow,noise]
// --real-without draws the real domain's look as usual but does not show the factors named: the
// same seed gives the same states with and without it (a network's failures, factor by factor).
// Items are written in shards of K (FILE_00000.h5, ...) joined by FILE.h5; a run that is
// interrupted leaves its finished shards, and the same command resumes where it stopped.
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "panda_bullet_sim/dataset_generator.h"

using namespace panda_bullet_sim;

namespace {

int usage(const std::string& error) {
  std::cerr
      << "generate_dataset: " << error << "\n"
      << "usage: generate_dataset --kind perception|dynamics --out FILE.h5 [--domain plain|real]\n"
         "         [--count N] [--seed S] [--jobs J] [--steps T] [--no-images] [--shard-size K]\n"
         "         [--length-min M] [--length-max M] [--params FILE] [--set key=value]...\n"
         "         [--real-without FACTOR,...]   (arm distractors texture colours light shadow "
         "noise)\n";
  return 2;
}

void printProgress(long done, long total, double seconds, bool final) {
  const int width = 30;
  const int filled = total > 0 ? static_cast<int>(width * done / total) : width;
  const double rate = seconds > 0 ? done / seconds : 0.0;
  const double eta = rate > 0 ? (total - done) / rate : 0.0;
  std::fprintf(stderr, "\r[%s%s] %ld/%ld items, %.1f items/s, %.0f s left   %s",
               std::string(filled, '#').c_str(), std::string(width - filled, ' ').c_str(), done,
               total, rate, eta, final ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace

int main(int argc, char** argv) {
  DatasetConfig config;
  std::string params_file;
  std::vector<std::string> overrides;
  int jobs = 1;
  bool kind_given = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
        return argv[++i];
      };
      if (arg == "--kind")
        config.kind = parseDatasetKind(value()), kind_given = true;
      else if (arg == "--domain")
        config.domain = parseDomain(value());
      else if (arg == "--real-without")
        config.real_without = value();
      else if (arg == "--count")
        config.count = std::stol(value());
      else if (arg == "--seed")
        config.seed = std::stoull(value());
      else if (arg == "--jobs")
        jobs = std::stoi(value());
      else if (arg == "--steps")
        config.steps = std::stoi(value());
      else if (arg == "--no-images")
        config.images = false;
      else if (arg == "--shard-size")
        config.shard_size = std::stol(value());
      else if (arg == "--length-min")
        config.length_min_m = std::stod(value());
      else if (arg == "--length-max")
        config.length_max_m = std::stod(value());
      else if (arg == "--out")
        config.out = value();
      else if (arg == "--params")
        params_file = value();
      else if (arg == "--set")
        overrides.push_back(value());
      else
        return usage("unknown argument " + arg);
    }
    if (!kind_given) return usage("--kind is required");
    if (jobs < 1) return usage("--jobs is " + std::to_string(jobs) + ", expected at least 1");
    if (config.kind == DatasetKind::kDynamics && config.shard_size == 1000) config.shard_size = 50;
    config.rope = loadRopeParams(params_file, overrides);
    config.validate();
  } catch (const std::exception& error) {
    return usage(error.what());
  }

  const long shards = config.numShards();
  std::cerr << "generate_dataset: " << config.count << " " << datasetKindName(config.kind)
            << " items (" << domainName(config.domain) << "), " << shards << " shard(s), " << jobs
            << " process(es) -> " << config.out << "\n";
  // A counter every process adds to, for one progress bar.
  auto* progress = static_cast<std::atomic<long>*>(mmap(nullptr, sizeof(std::atomic<long>),
                                                        PROT_READ | PROT_WRITE,
                                                        MAP_SHARED | MAP_ANONYMOUS, -1, 0));
  new (progress) std::atomic<long>(0);
  const auto start = std::chrono::steady_clock::now();
  std::vector<pid_t> children;
  for (int j = 0; j < jobs; ++j) {
    const pid_t pid = fork();
    if (pid < 0) {
      perror("generate_dataset: fork");
      return 1;
    }
    if (pid == 0) {
      try {
        for (long s = j; s < shards; s += jobs) generateShard(config, s, progress);
      } catch (const std::exception& error) {
        std::fprintf(stderr, "\ngenerate_dataset: %s\n", error.what());
        _exit(1);
      }
      _exit(0);
    }
    children.push_back(pid);
  }
  int failed = 0;
  std::size_t running = children.size();
  while (running > 0) {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid > 0) {
      --running;
      if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failed;
      continue;
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    printProgress(progress->load(), config.count, seconds, false);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  printProgress(progress->load(), config.count, seconds, true);
  if (failed) {
    std::cerr << "generate_dataset: " << failed << " process(es) failed; finished shards are kept "
              << "and the same command resumes\n";
    return 1;
  }
  try {
    writeVirtualIndex(config);
  } catch (const std::exception& error) {
    std::cerr << "generate_dataset: " << error.what() << "\n";
    return 1;
  }
  std::cerr << "generate_dataset: wrote " << config.out << " in " << seconds << " s\n";
  return 0;
}

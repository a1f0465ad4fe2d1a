// generate_dataset: HDF5 datasets for the learning tools (no ROS master needed).
//   rosrun panda_bullet_sim generate_dataset --kind perception|dynamics --out FILE.h5
//       [--domain plain|real] [--count N] [--seed S] [--jobs J] [--steps T] [--no-images]
//       [--shard-size K] [--length-min M] [--length-max M] [--params FILE] [--set key=value]...
//       [--real-without arm,distractors,texture,colours,light,shadow,noise]
//       [--shard I/N | --merge]
// --real-without draws the real domain's look as usual but does not show the factors named: the
// same seed gives the same states with and without it (a network's failures, factor by factor).
// Items are written in shards of K (FILE_00000.h5, ...) joined by FILE.h5; a run that is
// interrupted leaves its finished shards, and the same command resumes where it stopped.
// --shard I/N makes only the shards s with s % N == I and no FILE.h5: N such commands (on N
// machines or as N jobs of a batch system, the same flags otherwise) make the whole dataset, each
// item the same as one command makes it; the same command with --merge instead then checks that
// every shard is there (with these settings) and writes FILE.h5.
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <thread>
#include <utility>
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
         "noise)\n"
         "         [--shard I/N | --merge]\n";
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

// "I/N" -> (I, N); throws naming the value unless 0 <= I < N.
std::pair<long, long> parseShardPart(const std::string& text) {
  const auto slash = text.find('/');
  std::size_t used_i = 0, used_n = 0;
  long i = -1, n = 0;
  try {
    if (slash != std::string::npos) {
      i = std::stol(text.substr(0, slash), &used_i);
      n = std::stol(text.substr(slash + 1), &used_n);
    }
  } catch (const std::exception&) {
    i = -1;
  }
  if (slash == std::string::npos || used_i != slash || used_n != text.size() - slash - 1 || n < 1 ||
      i < 0 || i >= n)
    throw std::invalid_argument("--shard is '" + text + "', expected I/N with 0 <= I < N");
  return {i, n};
}

}  // namespace

int main(int argc, char** argv) {
  DatasetConfig config;
  std::string params_file;
  std::vector<std::string> overrides;
  int jobs = 1;
  bool kind_given = false;
  bool merge = false;
  std::pair<long, long> part{0, 1};  // this command's shards: s % part.second == part.first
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
      else if (arg == "--shard")
        part = parseShardPart(value());
      else if (arg == "--merge")
        merge = true;
      else
        return usage("unknown argument " + arg);
    }
    if (!kind_given) return usage("--kind is required");
    if (jobs < 1) return usage("--jobs is " + std::to_string(jobs) + ", expected at least 1");
    if (merge && part.second > 1) return usage("--merge and --shard exclude each other");
    if (config.kind == DatasetKind::kDynamics && config.shard_size == 1000) config.shard_size = 50;
    config.rope = loadRopeParams(params_file, overrides);
    config.validate();
  } catch (const std::exception& error) {
    return usage(error.what());
  }

  const long shards = config.numShards();
  if (merge) {
    std::vector<std::string> missing;
    for (long s = 0; s < shards; ++s)
      if (!std::filesystem::exists(config.shardPath(s)))
        missing.push_back(std::filesystem::path(config.shardPath(s)).filename().string());
    if (!missing.empty()) {
      std::cerr << "generate_dataset: --merge: " << missing.size() << " of " << shards
                << " shard(s) missing, for example " << missing.front()
                << "; run the --shard parts that make them first\n";
      return 1;
    }
    try {
      for (long s = 0; s < shards; ++s) generateShard(config, s, nullptr);  // checks settings
      writeVirtualIndex(config);
    } catch (const std::exception& error) {
      std::cerr << "generate_dataset: --merge: " << error.what() << "\n";
      return 1;
    }
    std::cerr << "generate_dataset: merged " << shards << " shard(s) into " << config.out << "\n";
    return 0;
  }
  long part_items = 0;
  for (long s = part.first; s < shards; s += part.second)
    part_items += std::min(config.shard_size, config.count - s * config.shard_size);
  if (part.second > 1)
    std::cerr << "generate_dataset: part " << part.first << "/" << part.second << ": " << part_items
              << " of the " << config.count << " items\n";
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
        for (long s = part.first + j * part.second; s < shards; s += jobs * part.second)
          generateShard(config, s, progress);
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
    printProgress(progress->load(), part_items, seconds, false);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  printProgress(progress->load(), part_items, seconds, true);
  if (failed) {
    std::cerr << "generate_dataset: " << failed << " process(es) failed; finished shards are kept "
              << "and the same command resumes\n";
    return 1;
  }
  if (part.second > 1) {
    std::cerr << "generate_dataset: part " << part.first << "/" << part.second << " done in "
              << seconds << " s; once every part is done, the same command with --merge "
              << "instead of --shard writes " << config.out << "\n";
    return 0;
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

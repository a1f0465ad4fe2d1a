// Dataset generation (DESIGN.md "Files"): HDF5 shards of rendered random ropes for perception,
// or of random-action sequences for dynamics, and one virtual HDF5 file that joins the shards.
// Every item (image or sequence) k draws from its own generator seeded with (seed, k), and the
// shards have a fixed size, so the same seed gives bit-identical files whatever the number of
// processes. A shard is written under a temporary name and renamed when complete.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "panda_bullet_sim/camera_renderer.h"
#include "panda_bullet_sim/rope_params.h"

namespace panda_bullet_sim {

enum class DatasetKind { kPerception, kDynamics };
DatasetKind parseDatasetKind(const std::string& name);
std::string datasetKindName(DatasetKind kind);

struct DatasetConfig {
  DatasetKind kind = DatasetKind::kPerception;
  Domain domain = Domain::kPlain;
  long count = 100;  ///< images (perception) or sequences (dynamics)
  std::uint64_t seed = 0;
  int steps = 100;             ///< actions per sequence (dynamics)
  bool images = true;          ///< dynamics: also render an image per state
  long shard_size = 1000;      ///< items per shard file
  double length_min_m = 0.63;  ///< rope length drawn uniformly per item in [min, max]
  double length_max_m = 1.25;
  double displacement_min_m = 0.01;  ///< dynamics: action length drawn in [min, max]
  double displacement_max_m = 0.03;
  /// Real domain: appearance factors drawn as usual but not shown (Appearance::without); the
  /// states, the actions and every other factor stay those of the same seed without it.
  std::string real_without;
  RopeParams rope;  ///< everything but the length
  std::string out;  ///< FILE.h5 (shards: FILE_00000.h5, ...)

  /// Throws std::invalid_argument naming the field and the value.
  void validate() const;
  long numShards() const { return (count + shard_size - 1) / shard_size; }
  /// The file shard `index` is written to (FILE.h5 itself when there is one shard).
  std::string shardPath(long index) const;
};

/// Writes shard `index` unless a complete one exists (resume). `progress` is increased by one
/// per finished item. Returns false when the shard was already there.
bool generateShard(const DatasetConfig& config, long index, std::atomic<long>* progress);

/// With more than one shard: writes `config.out` as an HDF5 file whose datasets are virtual
/// views joining every shard's datasets along the first axis, with the same attributes.
void writeVirtualIndex(const DatasetConfig& config);

}  // namespace panda_bullet_sim

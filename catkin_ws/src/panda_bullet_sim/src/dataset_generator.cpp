#include "panda_bullet_sim/dataset_generator.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <sstream>
#include <stdexcept>

#include <H5Cpp.h>

#include "panda_bullet_sim/rope_world.h"
#include "panda_bullet_sim/sim_config.h"
#include "panda_model/panda_kinematics.h"

namespace panda_bullet_sim {
namespace {

constexpr int kImagePx = 224;
constexpr int kPoints = rope_common::kNumRopePoints;
constexpr int kMaxActionDraws = 1000;
constexpr int kMaxSequenceRestarts = 20;

std::mt19937_64 itemGenerator(std::uint64_t seed, long item) {
  std::seed_seq sequence{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                         static_cast<std::uint32_t>(item), static_cast<std::uint32_t>(item >> 32)};
  return std::mt19937_64(sequence);
}

void writeStringAttribute(H5::H5Object& object, const std::string& name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  object.createAttribute(name, type, H5::DataSpace(H5S_SCALAR)).write(type, value);
}

void writeDoubleAttribute(H5::H5Object& object, const std::string& name, double value) {
  object.createAttribute(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(H5S_SCALAR))
      .write(H5::PredType::NATIVE_DOUBLE, &value);
}

void writeIntAttribute(H5::H5Object& object, const std::string& name, long long value) {
  object.createAttribute(name, H5::PredType::NATIVE_LLONG, H5::DataSpace(H5S_SCALAR))
      .write(H5::PredType::NATIVE_LLONG, &value);
}

H5::FileCreatPropList fileCreation() {
  H5::FileCreatPropList properties;
  H5Pset_obj_track_times(properties.getId(), false);
  return properties;
}

// The generator, seed, rope and camera parameters, on every file (shard or index).
void writeAttributes(H5::H5File& file, const DatasetConfig& config, long first, long count) {
  writeStringAttribute(file, "generator", "panda_bullet_sim generate_dataset");
  writeStringAttribute(file, "kind", datasetKindName(config.kind));
  writeStringAttribute(file, "domain", domainName(config.domain));
  if (!config.real_without.empty()) writeStringAttribute(file, "real_without", config.real_without);
  writeIntAttribute(file, "seed", static_cast<long long>(config.seed));
  writeIntAttribute(file, "first_item", first);
  writeIntAttribute(file, "count", count);
  writeIntAttribute(file, "total_count", config.count);
  writeIntAttribute(file, "shard_size", config.shard_size);
  writeDoubleAttribute(file, "length_min_m", config.length_min_m);
  writeDoubleAttribute(file, "length_max_m", config.length_max_m);
  if (config.kind == DatasetKind::kDynamics) {
    writeIntAttribute(file, "steps", config.steps);
    writeDoubleAttribute(file, "displacement_min_m", config.displacement_min_m);
    writeDoubleAttribute(file, "displacement_max_m", config.displacement_max_m);
  }
  writeStringAttribute(file, "rope_params_yaml", config.rope.toYaml());
  writeDoubleAttribute(file, "camera_workspace_m", config.rope.workspace_m);
  writeIntAttribute(file, "camera_size_px", kImagePx);
  writeStringAttribute(file, "camera_convention",
                       "top-down; image up = table +x, image left = table +y; pixel (i, j) "
                       "centre at (i, j); states in metres in the table frame");
  const Eigen::Vector3d base = defaultBaseInTable().translation();
  writeStringAttribute(
      file, "panda_base_in_table_m",
      std::to_string(base.x()) + " " + std::to_string(base.y()) + " " + std::to_string(base.z()));
}

H5::DataSet createDataset(H5::H5File& file, const std::string& name, const H5::PredType& type,
                          std::vector<hsize_t> dims, bool compress) {
  const H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  H5::DSetCreatPropList properties;
  H5Pset_obj_track_times(properties.getId(), false);  // no timestamps: same seed, same bytes
  std::vector<hsize_t> chunk = dims;
  chunk[0] = 1;
  if (dims.size() > 4) chunk[1] = 1;  // one image per chunk in sequences
  properties.setChunk(static_cast<int>(chunk.size()), chunk.data());
  if (compress) properties.setDeflate(1);
  return file.createDataSet(name, type, space, properties);
}

// Writes `data` as item `item` (the first index) of `dataset`.
template <typename T>
void writeItem(H5::DataSet& dataset, const H5::PredType& type, long item, const T* data) {
  H5::DataSpace file_space = dataset.getSpace();
  std::vector<hsize_t> dims(file_space.getSimpleExtentNdims());
  file_space.getSimpleExtentDims(dims.data());
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = static_cast<hsize_t>(item);
  count[0] = 1;
  file_space.selectHyperslab(H5S_SELECT_SET, count.data(), start.data());
  const H5::DataSpace memory_space(static_cast<int>(count.size()), count.data());
  dataset.write(data, type, memory_space, file_space);
}

// An attribute's value as text (strings as they are, numbers to full precision); "" if absent.
std::string attributeText(const H5::H5File& file, const std::string& name) {
  if (!file.attrExists(name)) return "";
  const H5::Attribute attribute = file.openAttribute(name);
  switch (attribute.getTypeClass()) {
    case H5T_STRING: {
      std::string value;
      attribute.read(attribute.getStrType(), value);
      return "'" + value + "'";
    }
    case H5T_INTEGER: {
      long long value = 0;
      attribute.read(H5::PredType::NATIVE_LLONG, &value);
      return std::to_string(value);
    }
    case H5T_FLOAT: {
      double value = 0.0;
      attribute.read(H5::PredType::NATIVE_DOUBLE, &value);
      char text[32];
      std::snprintf(text, sizeof(text), "%.17g", value);
      return text;
    }
    default:
      return "(an attribute of another type)";
  }
}

// Throws unless the finished shard at `path` was made with the settings this run would write
// into it (every attribute of writeAttributes): extending a dataset with shards of another seed,
// kind, domain, rope or item range would mix two datasets under one index.
void checkShardSettings(const std::string& path, const DatasetConfig& config, long first,
                        long count) {
  H5::H5File done(path, H5F_ACC_RDONLY);  // throws for a damaged file
  H5::FileAccPropList in_memory;
  in_memory.setCore(1 << 16, false);
  H5::H5File expected("settings.h5", H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, in_memory);
  writeAttributes(expected, config, first, count);
  for (int a = 0; a < expected.getNumAttrs(); ++a) {
    const std::string name = expected.openAttribute(static_cast<unsigned>(a)).getName();
    std::string want = attributeText(expected, name), got = attributeText(done, name);
    if (want != got && want.find('\n') != std::string::npos && !got.empty()) {
      // A YAML block (the rope's parameters): name its first line that differs.
      std::istringstream a(want.substr(1, want.size() - 2)), b(got.substr(1, got.size() - 2));
      std::string line_a, line_b;
      while (true) {
        const bool more_a = static_cast<bool>(std::getline(a, line_a));
        const bool more_b = static_cast<bool>(std::getline(b, line_b));
        if (!more_a) line_a.clear();
        if (!more_b) line_b.clear();
        if (line_a != line_b || (!more_a && !more_b)) break;
      }
      want = "'" + line_a + "'";
      got = "'" + line_b + "'";
    }
    if (want != got)
      throw std::runtime_error(path + " was made with other settings: its " + name + " is " +
                               (got.empty() ? "missing" : got) + ", this run's " + want +
                               "; remove the dataset's files or run with the same settings");
  }
}

// An arm pose above a point of the rope (for real-domain occlusion), or `fallback`.
JointVector armAbove(const PandaKinematics& kinematics, const Eigen::Vector2d& xy,
                     std::mt19937_64& rng, const JointVector& fallback) {
  std::uniform_real_distribution<double> height(0.03, 0.2), yaw(-M_PI, M_PI);
  try {
    return kinematics.inverseTopDownInTable({xy.x(), xy.y(), height(rng)}, yaw(rng));
  } catch (const panda_model::UnreachableError&) {
    return fallback;
  }
}

void copyImage(const cv::Mat& image, std::uint8_t* out) {
  for (int v = 0; v < image.rows; ++v)
    std::memcpy(out + static_cast<std::size_t>(v) * image.cols * 3, image.ptr(v), image.cols * 3);
}

}  // namespace

DatasetKind parseDatasetKind(const std::string& name) {
  if (name == "perception") return DatasetKind::kPerception;
  if (name == "dynamics") return DatasetKind::kDynamics;
  throw std::invalid_argument("kind is '" + name + "', expected perception or dynamics");
}

std::string datasetKindName(DatasetKind kind) {
  return kind == DatasetKind::kPerception ? "perception" : "dynamics";
}

void DatasetConfig::validate() const {
  auto fail = [](const std::string& text) { throw std::invalid_argument(text); };
  if (count < 1) fail("count is " + std::to_string(count) + ", expected at least 1");
  if (shard_size < 1) fail("shard_size is " + std::to_string(shard_size) + ", expected >= 1");
  if (kind == DatasetKind::kDynamics && steps < 1)
    fail("steps is " + std::to_string(steps) + ", expected at least 1");
  if (!(length_min_m > 0.0) || !(length_max_m >= length_min_m))
    fail("rope length range is " + std::to_string(length_min_m) + " to " +
         std::to_string(length_max_m) + " m, expected 0 < min <= max");
  if (!(displacement_min_m > 0.0) || !(displacement_max_m >= displacement_min_m) ||
      displacement_max_m > rope.max_displacement_m)
    fail("displacement range is " + std::to_string(displacement_min_m) + " to " +
         std::to_string(displacement_max_m) + " m, expected 0 < min <= max <= max_displacement_m");
  if (out.size() < 4 || out.substr(out.size() - 3) != ".h5")
    fail("out is '" + out + "', expected a path ending in .h5");
  if (!real_without.empty()) {
    if (domain != Domain::kReal)
      fail("real_without is '" + real_without + "', which needs the real domain");
    (void)Appearance().without(real_without);  // throws naming an unknown factor
  }
  rope.validate();
}

std::string DatasetConfig::shardPath(long index) const {
  if (numShards() == 1) return out;
  char suffix[32];
  std::snprintf(suffix, sizeof(suffix), "_%05ld.h5", index);
  return out.substr(0, out.size() - 3) + suffix;
}

bool generateShard(const DatasetConfig& config, long index, std::atomic<long>* progress) {
  const std::string path = config.shardPath(index);
  const long first = index * config.shard_size;
  const long count = std::min(config.shard_size, config.count - first);
  if (std::filesystem::exists(path)) {
    checkShardSettings(path, config, first, count);
    if (progress) *progress += count;
    return false;
  }
  const std::string partial = path + ".partial";
  const PandaKinematics kinematics(defaultBaseInTable());
  const JointVector parked = PandaLimits::ready();
  {
    H5::H5File file(partial, H5F_ACC_TRUNC, fileCreation());
    writeAttributes(file, config, first, count);
    const hsize_t n = static_cast<hsize_t>(count);
    const bool dynamics = config.kind == DatasetKind::kDynamics;
    const hsize_t t1 = static_cast<hsize_t>(config.steps) + 1;
    H5::DataSet lengths =
        createDataset(file, "rope_length_m", H5::PredType::NATIVE_FLOAT, {n}, false);
    H5::DataSet states =
        dynamics
            ? createDataset(file, "states", H5::PredType::NATIVE_FLOAT, {n, t1, kPoints, 2}, false)
            : createDataset(file, "states", H5::PredType::NATIVE_FLOAT, {n, kPoints, 2}, false);
    H5::DataSet images, nodes, deltas;
    const bool with_images = !dynamics || config.images;
    if (with_images)
      images = dynamics ? createDataset(file, "images", H5::PredType::NATIVE_UINT8,
                                        {n, t1, kImagePx, kImagePx, 3}, true)
                        : createDataset(file, "images", H5::PredType::NATIVE_UINT8,
                                        {n, kImagePx, kImagePx, 3}, true);
    if (dynamics) {
      const hsize_t t = static_cast<hsize_t>(config.steps);
      nodes = createDataset(file, "action_node", H5::PredType::NATIVE_INT16, {n, t}, false);
      deltas = createDataset(file, "action_delta", H5::PredType::NATIVE_FLOAT, {n, t, 2}, false);
    }

    for (long k = 0; k < count; ++k) {
      const long item = first + k;
      std::mt19937_64 rng = itemGenerator(config.seed, item);
      RopeParams params = config.rope;
      params.length_m =
          std::uniform_real_distribution<double>(config.length_min_m, config.length_max_m)(rng);
      const rope_common::TopDownCamera camera(params.workspace_m, kImagePx);
      const CameraRenderer renderer(camera, params.radius_m, kinematics);
      Appearance look = config.domain == Domain::kReal
                            ? Appearance::randomReal(rng, params.workspace_m)
                            : Appearance::plain();
      // The image shows `shown`; `look` drives the generator exactly as without real_without,
      // rendered and discarded so that the noise draws, and with them everything after, match.
      const Appearance shown =
          config.real_without.empty() ? look : look.without(config.real_without);
      auto render = [&](const rope_common::Polyline& rope_nodes, const JointVector& q) {
        if (config.real_without.empty()) return renderer.renderTopDown(rope_nodes, look, q, rng);
        std::mt19937_64 same = rng;
        (void)renderer.renderTopDown(rope_nodes, look, q, rng);
        return renderer.renderTopDown(rope_nodes, shown, q, same);
      };
      const float length = static_cast<float>(params.length_m);
      writeItem(lengths, H5::PredType::NATIVE_FLOAT, k, &length);

      if (!dynamics) {
        rope_common::RandomRopeParams random;
        random.length_m = params.length_m;
        random.workspace_m = params.workspace_m;
        const rope_common::Polyline rope = rope_common::randomBSplineRope(rng, random);
        const rope_common::RopePoints state = rope_common::resampleToState(rope);
        Eigen::Matrix<float, kPoints, 2, Eigen::RowMajor> out = state.cast<float>();
        writeItem(states, H5::PredType::NATIVE_FLOAT, k, out.data());
        const int node = std::uniform_int_distribution<int>(0, kPoints - 1)(rng);
        const JointVector q =
            look.draw_arm ? armAbove(kinematics, state.row(node), rng, parked) : parked;
        const cv::Mat image = render(rope, q);
        writeItem(images, H5::PredType::NATIVE_UINT8, k, image.data);
      } else {
        const int t_steps = config.steps;
        std::vector<float> seq_states(static_cast<std::size_t>(t1) * kPoints * 2);
        std::vector<std::int16_t> seq_nodes(t_steps);
        std::vector<float> seq_deltas(static_cast<std::size_t>(t_steps) * 2);
        std::vector<std::uint8_t> seq_images(
            with_images ? static_cast<std::size_t>(t1) * kImagePx * kImagePx * 3 : 0);
        std::uniform_int_distribution<int> pick_node(0, kPoints - 1);
        std::uniform_real_distribution<double> pick_length(config.displacement_min_m,
                                                           config.displacement_max_m),
            pick_angle(-M_PI, M_PI);
        bool done = false;
        for (int restart = 0; restart < kMaxSequenceRestarts && !done; ++restart) {
          try {
            RopeWorld world(params);
            world.resetRandom(rng);
            JointVector q = parked;
            for (int t = 0;; ++t) {
              const rope_common::RopePoints state = world.state();
              Eigen::Matrix<float, kPoints, 2, Eigen::RowMajor> out = state.cast<float>();
              std::copy(out.data(), out.data() + kPoints * 2,
                        seq_states.begin() + static_cast<long>(t) * kPoints * 2);
              if (with_images) {
                const cv::Mat image = render(world.nodePositions(), q);
                copyImage(image, seq_images.data() +
                                     static_cast<std::size_t>(t) * kImagePx * kImagePx * 3);
              }
              if (t == t_steps) break;
              for (int draw = 0;; ++draw) {
                if (draw == kMaxActionDraws)
                  throw std::runtime_error("no action inside the workspace in " +
                                           std::to_string(kMaxActionDraws) + " draws");
                const int node = pick_node(rng);
                const double l = pick_length(rng), a = pick_angle(rng);
                const Eigen::Vector2d delta(l * std::cos(a), l * std::sin(a));
                try {
                  world.applyAction(node, delta);
                } catch (const std::invalid_argument&) {
                  continue;  // would leave the workspace: draw another
                }
                seq_nodes[t] = static_cast<std::int16_t>(node);
                seq_deltas[2 * t] = static_cast<float>(delta.x());
                seq_deltas[2 * t + 1] = static_cast<float>(delta.y());
                if (look.draw_arm)
                  q = armAbove(kinematics, state.row(node).transpose() + delta, rng, parked);
                break;
              }
            }
            done = true;
          } catch (const RopeInstabilityError& error) {
            // The sequence is drawn again from where the generator stands: still deterministic.
            std::fprintf(stderr, "\nitem %ld: %s; drawing the sequence again\n", item,
                         error.what());
          }
        }
        if (!done)
          throw std::runtime_error("item " + std::to_string(item) + ": unstable " +
                                   std::to_string(kMaxSequenceRestarts) + " times");
        writeItem(states, H5::PredType::NATIVE_FLOAT, k, seq_states.data());
        writeItem(nodes, H5::PredType::NATIVE_INT16, k, seq_nodes.data());
        writeItem(deltas, H5::PredType::NATIVE_FLOAT, k, seq_deltas.data());
        if (with_images) writeItem(images, H5::PredType::NATIVE_UINT8, k, seq_images.data());
      }
      if (progress) ++*progress;
    }
  }
  std::filesystem::rename(partial, path);
  return true;
}

void writeVirtualIndex(const DatasetConfig& config) {
  const long shards = config.numShards();
  if (shards <= 1) return;
  const std::string partial = config.out + ".partial";
  {
    H5::H5File first(config.shardPath(0), H5F_ACC_RDONLY);
    H5::H5File index(partial, H5F_ACC_TRUNC, fileCreation());
    writeAttributes(index, config, 0, config.count);
    writeIntAttribute(index, "shards", shards);
    for (hsize_t d = 0; d < first.getNumObjs(); ++d) {
      const std::string name = first.getObjnameByIdx(d);
      H5::DataSet source = first.openDataSet(name);
      H5::DataSpace source_space = source.getSpace();
      const int rank = source_space.getSimpleExtentNdims();
      std::vector<hsize_t> dims(rank);
      source_space.getSimpleExtentDims(dims.data());
      dims[0] = static_cast<hsize_t>(config.count);
      H5::DataSpace virtual_space(rank, dims.data());
      H5::DSetCreatPropList properties;
      H5Pset_obj_track_times(properties.getId(), false);
      for (long s = 0; s < shards; ++s) {
        const long count = std::min(config.shard_size, config.count - s * config.shard_size);
        std::vector<hsize_t> shard_dims = dims, start(rank, 0);
        shard_dims[0] = static_cast<hsize_t>(count);
        start[0] = static_cast<hsize_t>(s * config.shard_size);
        H5::DataSpace shard_space(rank, shard_dims.data());
        virtual_space.selectHyperslab(H5S_SELECT_SET, shard_dims.data(), start.data());
        // A name relative to the index: the library looks for it beside the index file.
        const std::string file = std::filesystem::path(config.shardPath(s)).filename().string();
        if (H5Pset_virtual(properties.getId(), virtual_space.getId(), file.c_str(), name.c_str(),
                           shard_space.getId()) < 0)
          throw std::runtime_error("cannot map " + name + " of " + file + " into " + config.out);
      }
      virtual_space.selectAll();
      index.createDataSet(name, source.getDataType(), virtual_space, properties);
    }
  }
  std::filesystem::rename(partial, config.out);
}

}  // namespace panda_bullet_sim

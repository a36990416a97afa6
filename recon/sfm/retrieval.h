// Image retrieval over the SIFT features the engine already extracted: a bag
// of visual words with tf-idf weights, so that a shot whose neighbours are not
// its neighbours in capture order (a shuffled or gappy folder) still finds
// the shots that see the same part of the object, without matching it with
// every shot.
//
//   ImageRetrieval retrieval(options);
//   retrieval.Add(id, features.descriptors);   // per shot, cheap (no training)
//   retrieval.Query(id, 5);                    // best first; trains lazily
//
// The vocabulary is k-means (OpenCV) on a seeded sample of the pool's
// descriptors, retrained when the pool has grown by `retrain_growth` since the
// last training; words are assigned by a FLANN k-d tree. Scores are the
// cosine of the L2-normalised tf-idf vectors (idf over the current pool).
// Not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/features.h"

namespace viewsphere {

struct RetrievalOptions {
  // Visual words of the vocabulary (k-means clusters).
  int num_words = 256;
  // Descriptors drawn from each shot to train the vocabulary ...
  int training_descriptors_per_image = 300;
  // ... and at most this many in all (bounds the k-means cost: ~1 s at 20000 x 256).
  int max_training_descriptors = 20000;
  // k-means iterations (Lloyd steps after k-means++ seeding).
  int kmeans_iterations = 6;
  // The vocabulary is retrained when the pool has this many times as many
  // shots as at the last training (amortises training; > 1).
  double retrain_growth = 2.0;
  // FLANN k-d tree: trees and leaves checked per descriptor (assignment speed vs exactness).
  int flann_trees = 4;
  int flann_checks = 32;
  // Seed of the descriptor sample and of k-means++ (repeatable rankings).
  uint64_t seed = 20261216;
  Status Check() const;
};

class ImageRetrieval {
 public:
  explicit ImageRetrieval(RetrievalOptions options);
  ~ImageRetrieval();
  ImageRetrieval(const ImageRetrieval&) = delete;
  ImageRetrieval& operator=(const ImageRetrieval&) = delete;

  // Adds a shot's descriptors, by pointer: they must stay alive and unchanged
  // while the shot is in the pool (the engine's shots own them). An id added
  // again replaces the earlier descriptors.
  void Add(image_id_t image_id, const SiftDescriptors* descriptors);
  // Drops a shot from the pool (unknown ids are ignored).
  void Remove(image_id_t image_id);
  // The other shots of the pool ranked by similarity to `image_id`, best
  // first, at most `max_results` (all when < 0). Empty for an unknown id or a
  // pool of one shot.
  std::vector<std::pair<image_id_t, double>> Query(image_id_t image_id, int max_results);

  int NumImages() const { return static_cast<int>(images_.size()); }
  // Words of the current vocabulary (0 before the first query).
  int NumWords() const;
  // Times the vocabulary was trained (for tests and benchmarks).
  int NumTrainings() const { return trainings_; }

 private:
  struct Image;
  struct Vocabulary;
  void Train();
  void Assign(Image* image) const;

  RetrievalOptions options_;
  std::map<image_id_t, std::unique_ptr<Image>> images_;
  std::unique_ptr<Vocabulary> vocabulary_;
  int trained_pool_size_ = 0;
  int trainings_ = 0;
};

}  // namespace viewsphere

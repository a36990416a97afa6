#include "recon/sfm/retrieval.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

namespace viewsphere {

struct ImageRetrieval::Image {
  const SiftDescriptors* descriptors = nullptr;
  // (word, count), sorted by word; valid for vocabulary `generation`.
  std::vector<std::pair<int, int>> words;
  int total = 0;
  int generation = -1;
};

struct ImageRetrieval::Vocabulary {
  cv::Mat centers;  // num_words x 128, CV_32F
  std::unique_ptr<cv::flann::Index> index;
  int generation = 0;
};

Status RetrievalOptions::Check() const {
  if (num_words < 2) return Status(StatusCode::kInvalidArgument, "retrieval num_words must be >= 2");
  if (training_descriptors_per_image < 1 || max_training_descriptors < num_words)
    return Status(StatusCode::kInvalidArgument,
                  "retrieval: training_descriptors_per_image >= 1 and max_training_descriptors >= num_words");
  if (kmeans_iterations < 1) return Status(StatusCode::kInvalidArgument, "retrieval kmeans_iterations must be >= 1");
  if (!(retrain_growth > 1.0)) return Status(StatusCode::kInvalidArgument, "retrieval retrain_growth must be > 1");
  if (flann_trees < 1 || flann_checks < 1)
    return Status(StatusCode::kInvalidArgument, "retrieval flann_trees and flann_checks must be >= 1");
  return Status::Ok();
}

ImageRetrieval::ImageRetrieval(RetrievalOptions options) : options_(options) {
  VS_CHECK_MSG(options_.Check().ok(), options_.Check().message());
}

ImageRetrieval::~ImageRetrieval() = default;

int ImageRetrieval::NumWords() const { return vocabulary_ ? vocabulary_->centers.rows : 0; }

void ImageRetrieval::Add(image_id_t image_id, const SiftDescriptors* descriptors) {
  VS_CHECK(descriptors != nullptr);
  auto image = std::make_unique<Image>();
  image->descriptors = descriptors;
  images_[image_id] = std::move(image);
}

void ImageRetrieval::Remove(image_id_t image_id) { images_.erase(image_id); }

void ImageRetrieval::Train() {
  // A seeded sample, the same share from every shot (bounded in all).
  const int num_images = static_cast<int>(images_.size());
  const int per_image =
      std::max(1, std::min(options_.training_descriptors_per_image, options_.max_training_descriptors / num_images));
  cv::RNG rng(options_.seed);
  std::vector<const uint8_t*> rows;
  for (const auto& [id, image] : images_) {
    const int n = static_cast<int>(image->descriptors->rows());
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    const int take = std::min(n, per_image);
    for (int i = 0; i < take; ++i) std::swap(order[i], order[i + rng.uniform(0, n - i)]);
    for (int i = 0; i < take; ++i) rows.push_back(image->descriptors->data() + 128 * order[i]);
  }
  vocabulary_.reset();
  trained_pool_size_ = num_images;
  if (rows.size() < 2) return;
  cv::Mat sample(static_cast<int>(rows.size()), 128, CV_32F);
  for (int r = 0; r < sample.rows; ++r)
    for (int c = 0; c < 128; ++c) sample.at<float>(r, c) = rows[r][c];
  // At least ~8 descriptors per word, so that a small pool gets a coarse vocabulary.
  const int k = std::max(2, std::min(options_.num_words, sample.rows / 8));
  cv::Mat labels;
  auto vocabulary = std::make_unique<Vocabulary>();
  // k-means++ seeding draws from the calling thread's generator.
  cv::setRNGSeed(static_cast<int>(options_.seed & 0x7fffffff));
  cv::kmeans(sample, k, labels, cv::TermCriteria(cv::TermCriteria::MAX_ITER, options_.kmeans_iterations, 0.0), 1,
             cv::KMEANS_PP_CENTERS, vocabulary->centers);
  vocabulary->index =
      std::make_unique<cv::flann::Index>(vocabulary->centers, cv::flann::KDTreeIndexParams(options_.flann_trees));
  vocabulary->generation = ++trainings_;
  vocabulary_ = std::move(vocabulary);
}

void ImageRetrieval::Assign(Image* image) const {
  image->words.clear();
  image->total = 0;
  image->generation = vocabulary_->generation;
  const int n = static_cast<int>(image->descriptors->rows());
  if (n == 0) return;
  cv::Mat query(n, 128, CV_32F);
  const uint8_t* data = image->descriptors->data();
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < 128; ++c) query.at<float>(r, c) = data[128 * r + c];
  cv::Mat indices, distances;
  vocabulary_->index->knnSearch(query, indices, distances, 1, cv::flann::SearchParams(options_.flann_checks));
  std::vector<int> counts(vocabulary_->centers.rows, 0);
  for (int r = 0; r < n; ++r) {
    const int word = indices.at<int>(r, 0);
    if (word >= 0 && word < static_cast<int>(counts.size())) ++counts[word];
  }
  for (int w = 0; w < static_cast<int>(counts.size()); ++w)
    if (counts[w] > 0) {
      image->words.push_back({w, counts[w]});
      image->total += counts[w];
    }
}

std::vector<std::pair<image_id_t, double>> ImageRetrieval::Query(image_id_t image_id, int max_results) {
  std::vector<std::pair<image_id_t, double>> ranked;
  auto query = images_.find(image_id);
  if (query == images_.end() || images_.size() < 2) return ranked;
  if (!vocabulary_ || static_cast<double>(images_.size()) >= options_.retrain_growth * trained_pool_size_) Train();
  if (!vocabulary_) return ranked;
  for (auto& [id, image] : images_)
    if (image->generation != vocabulary_->generation) Assign(image.get());

  // idf over the current pool: words every shot has say nothing.
  std::vector<int> document_frequency(vocabulary_->centers.rows, 0);
  for (const auto& [id, image] : images_)
    for (const auto& [word, count] : image->words) ++document_frequency[word];
  const double num_images = static_cast<double>(images_.size());
  auto weights = [&](const Image& image) {
    std::vector<std::pair<int, double>> w;
    double norm = 0.0;
    for (const auto& [word, count] : image.words) {
      const double value = (static_cast<double>(count) / image.total) * std::log(num_images / document_frequency[word]);
      if (value <= 0.0) continue;
      w.push_back({word, value});
      norm += value * value;
    }
    if (norm > 0.0)
      for (auto& entry : w) entry.second /= std::sqrt(norm);
    return w;
  };
  const std::vector<std::pair<int, double>> q = weights(*query->second);
  for (const auto& [id, image] : images_) {
    if (id == image_id) continue;
    const std::vector<std::pair<int, double>> d = weights(*image);
    double score = 0.0;
    for (size_t i = 0, j = 0; i < q.size() && j < d.size();) {
      if (q[i].first == d[j].first) {
        score += q[i].second * d[j].second;
        ++i;
        ++j;
      } else if (q[i].first < d[j].first) {
        ++i;
      } else {
        ++j;
      }
    }
    ranked.push_back({id, score});
  }
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  if (max_results >= 0 && static_cast<int>(ranked.size()) > max_results) ranked.resize(max_results);
  return ranked;
}

}  // namespace viewsphere

#include "suggest.h"

#include <algorithm>
#include <numeric>

namespace handeye::cli {
namespace {

// The long options (--name) of `app` and of the commands above it: CLI11 accepts those too
// after a subcommand when they are the parent's.
std::vector<std::string> options_of(const CLI::App* app) {
  std::vector<std::string> names;
  for (; app != nullptr; app = app->get_parent()) {
    for (const CLI::Option* opt : app->get_options()) {
      for (const auto& l : opt->get_lnames()) names.push_back("--" + l);
      for (const auto& s : opt->get_snames()) names.push_back("-" + s);
    }
  }
  return names;
}

const CLI::Option* find_option(const CLI::App* app, const std::string& name) {
  for (; app != nullptr; app = app->get_parent()) {
    for (const CLI::Option* opt : app->get_options()) {
      if (opt->check_name(name)) return opt;
    }
  }
  return nullptr;
}

const CLI::App* find_subcommand(const CLI::App* app, const std::string& name) {
  for (const CLI::App* sub : app->get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->check_name(name)) return sub;
  }
  return nullptr;
}

}  // namespace

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), std::size_t{0});
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string nearest(std::string_view typed, const std::vector<std::string>& candidates) {
  const std::size_t limit = std::clamp<std::size_t>(typed.size() / 3, 1, 3);
  std::string best;
  std::size_t best_distance = limit + 1;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(typed, c);
    if (d < best_distance) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

std::string suggestion(const CLI::App& app, int argc, const char* const* argv) {
  const CLI::App* current = &app;
  bool value_expected = false;
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word == "--") break;
    if (word.size() > 1 && word[0] == '-' && !value_expected) {
      const std::string name = word.substr(0, word.find('='));
      const CLI::Option* opt = find_option(current, name);
      if (opt == nullptr) {
        const std::string near = nearest(name, options_of(current));
        return near.empty() ? std::string() : "did you mean '" + near + "'?";
      }
      value_expected = word.find('=') == std::string::npos && opt->get_items_expected_max() > 0;
      continue;
    }
    if (value_expected) {
      value_expected = false;
      continue;
    }
    if (const CLI::App* sub = find_subcommand(current, word)) {
      current = sub;
      continue;
    }
    const auto subs = current->get_subcommands([](const CLI::App*) { return true; });
    if (subs.empty()) continue;  // a positional argument
    std::vector<std::string> names;
    names.reserve(subs.size());
    for (const CLI::App* sub : subs) names.push_back(sub->get_name());
    const std::string near = nearest(word, names);
    return near.empty() ? std::string() : "did you mean '" + near + "'?";
  }
  return {};
}

}  // namespace handeye::cli

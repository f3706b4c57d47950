#pragma once
// Crash-safe file writes: the content goes to a temporary file in the same directory, is fsynced,
// renamed over the target and the directory fsynced, so a reader (or a crash) sees either the old
// file or the new one, never a torn one.
#include <filesystem>
#include <string_view>

namespace handeye {

// Throws std::runtime_error naming the file and the failing step.
void write_file_atomically(const std::filesystem::path& file, std::string_view content);

}  // namespace handeye

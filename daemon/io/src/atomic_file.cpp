#include "handeye/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <system_error>

namespace handeye {
namespace {

constexpr std::size_t kTempSuffix = 6;  // mkstemp's XXXXXX

[[noreturn]] void fail(const std::filesystem::path& file, const char* step) {
  const int err = errno;
  // The code lets a caller tell a full disk (ENOSPC) from a read-only one (EROFS); what() ends
  // in the error's text ("...: write: No space left on device").
  throw std::system_error(err, std::generic_category(), file.string() + ": " + step);
}

}  // namespace

bool is_atomic_write_temp(const std::string& name) {
  // "." + target name + "." + six characters of mkstemp.
  if (name.size() < 1 + 1 + 1 + kTempSuffix || name.front() != '.') return false;
  const auto dot = name.size() - kTempSuffix - 1;
  if (name[dot] != '.' || dot < 2) return false;
  for (std::size_t i = dot + 1; i < name.size(); ++i) {
    const char c = name[i];
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'))) return false;
  }
  return true;
}

std::size_t remove_atomic_write_temps(const std::filesystem::path& dir) {
  std::size_t removed = 0;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    std::error_code entry_ec;
    if (!entry.is_regular_file(entry_ec) || !is_atomic_write_temp(entry.path().filename().string())) continue;
    if (std::filesystem::remove(entry.path(), entry_ec)) ++removed;
  }
  return removed;
}

void write_file_atomically(const std::filesystem::path& file, std::string_view content) {
  const auto dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  std::string temp = (dir / ("." + file.filename().string() + ".XXXXXX")).string();
  const int fd = ::mkstemp(temp.data());
  if (fd < 0) fail(file, "cannot create a temporary file");
  std::size_t written = 0;
  while (written < content.size()) {
    const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(temp.c_str());
      errno = err;
      fail(file, "write");
    }
    written += static_cast<std::size_t>(n);
  }
  // mkstemp makes 0600; results are for the operators' group to read.
  if (::fchmod(fd, 0640) != 0 || ::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    ::unlink(temp.c_str());
    errno = err;
    fail(file, "fsync");
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    errno = err;
    fail(file, "close");
  }
  if (::rename(temp.c_str(), file.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    errno = err;
    fail(file, "rename");
  }
  // The rename itself is durable only once the directory is.
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

}  // namespace handeye

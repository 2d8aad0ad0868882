// One rule for what a path may be: data is read only from regular files (a FIFO would block
// the reader forever, a device never ends), and an output only ever replaces a regular file (an
// atomic rename over a device node, a FIFO or a directory would replace the node itself). A
// symbolic link counts as what it points to when read and is itself replaced when written.
#pragma once

#include <string>

namespace edgevln {

// Throws "PATH: is a FIFO (named pipe), expected a regular file" and the like; a missing path
// is left to the reader, whose own error names it.
void require_regular_input(const std::string& path);
// Throws unless PATH is missing, a regular file or a symbolic link.
void require_replaceable_output(const std::string& path);

}  // namespace edgevln

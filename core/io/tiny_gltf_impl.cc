// tinygltf's implementation, compiled into nfdt_io rather than taken from
// Debian's libtinygltf.so: Debian's libdraco.so.7 exports the tinygltf it
// bundles (an older version, whose TinyGLTF keeps its file callbacks at
// another offset), and being linked first it answered every call made
// through the 2.7.0 header. SetImageLoader then wrote into the loader's
// error string and external .gltf buffers failed ("FS callback[s] not set");
// a definition in the executable binds first. Images are never decoded nor
// read from files (rigs need none); the macros are nfdt_io's compile
// definitions, so every file including tiny_gltf.h sees the same class.
#define TINYGLTF_IMPLEMENTATION
#include "tiny_gltf.h"

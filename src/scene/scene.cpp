#include "smoe/scene/scene.h"

namespace smoe {

Bounds3f Scene::Bounds() const {
  Bounds3f b;
  for (const Object& o : objects)
    for (const Vec3f& p : o.mesh.positions) b.Extend(p);
  return b;
}

int Scene::FindObject(const std::string& path) const {
  for (size_t i = 0; i < objects.size(); ++i)
    if (objects[i].path == path) return int(i);
  return -1;
}

std::vector<std::string> Scene::ObjectNames() const {
  std::vector<std::string> names;
  names.reserve(objects.size());
  for (const Object& o : objects) names.push_back(o.path);
  return names;
}

size_t Scene::TriangleCount() const {
  size_t n = 0;
  for (const Object& o : objects) n += o.mesh.TriangleCount();
  return n;
}

}  // namespace smoe

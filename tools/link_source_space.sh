#!/usr/bin/env bash
# Lays out the catkin workspace's source space: WS/src/PACKAGE is a directory holding one link per top-level entry
# of the repository ROOT except .ws and .git. It is not a single link back to ROOT: ROOT holds the workspace, so
# such a link would be a file system loop, and rosrun (which runs `find -L` over the package) would report it on
# every call. Run by `make build` each time: new entries get a link, links to removed entries go, and an old-style
# single link is replaced.
#   tools/link_source_space.sh ROOT WS PACKAGE
set -euo pipefail
if [ $# -ne 3 ]; then
  echo "usage: $0 ROOT WS PACKAGE" >&2
  exit 2
fi
root=$(cd "$1" && pwd)
package_dir="$2/src/$3"
mkdir -p "$2/src"
if [ -L "$package_dir" ]; then
  rm "$package_dir"  # the old layout's link to ROOT (removes the link only)
fi
mkdir -p "$package_dir"

shopt -s dotglob nullglob
for link in "$package_dir"/*; do
  name=$(basename "$link")
  if [ ! -L "$link" ]; then
    echo "$0: $link is not a link; the source space holds only links to $root (remove it)" >&2
    exit 1
  fi
  # A link to leave out, to an entry that is gone, or to where the repository was before it moved.
  if [ "$name" = .ws ] || [ "$name" = .git ] || [ ! -e "$root/$name" ] || [ "$(readlink "$link")" != "$root/$name" ]
  then
    rm "$link"
  fi
done
for entry in "$root"/*; do
  name=$(basename "$entry")
  if [ "$name" = .ws ] || [ "$name" = .git ] || [ -L "$package_dir/$name" ]; then
    continue
  fi
  ln -s "$entry" "$package_dir/$name"
done

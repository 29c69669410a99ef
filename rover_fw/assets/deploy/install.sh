#!/bin/sh
# Offline install of this rover-fw bundle (docs/deploying.md):
#   sudo ./install.sh [--prefix /opt/rover-fw] [--target TEXT] [--skip-doctor] [--root DIR]
# checks the files, builds the release's venv from wheels/ with no package index
# (pip --no-index, pip's own config and environment ignored), then runs that venv's
# `rover-fw install`, which writes the units and rules, runs the doctor and only then
# moves the service to this release. PYTHON=/path/to/python3.11 picks the interpreter.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
field() { sed -n "s/^  \"$1\": \"\(.*\)\",\{0,1\}\$/\1/p" "$here/bundle.json"; }
release=$(field release)
arch=$(field arch)
python_version=$(field python)
prefix=/opt/rover-fw
previous_arg=
for arg in "$@"; do
  [ "$previous_arg" = --prefix ] && prefix=$arg
  case $arg in --prefix=*) prefix=${arg#--prefix=} ;; esac
  previous_arg=$arg
done
case $prefix in /*) ;; *) prefix=$(pwd)/$prefix ;; esac
if [ "$(uname -m)" != "$arch" ]; then
  echo "error: this bundle is for $arch; this machine is $(uname -m)" >&2
  exit 2
fi
python=${PYTHON:-python$python_version}
if ! "$python" -c "import sys; sys.exit(sys.version_info[:2] != tuple(map(int, '$python_version'.split('.'))))" 2>/dev/null; then
  echo "error: needs Python $python_version with venv ($python not usable); install python$python_version python$python_version-venv or set PYTHON" >&2
  exit 2
fi
(cd "$here" && sha256sum --quiet --strict -c SHA256SUMS) || { echo "error: bundle files damaged (SHA256SUMS)" >&2; exit 2; }
venv=$prefix/releases/$release/venv
if [ ! -f "$venv/.rover-fw-complete" ]; then
  echo "building $venv offline from $here/wheels ..."
  "$python" -m venv --clear "$venv"
  PIP_CONFIG_FILE=/dev/null "$venv/bin/python" -m pip --isolated install --quiet \
    --disable-pip-version-check --no-index --find-links "$here/wheels" \
    --requirement "$here/requirements.lock"
  touch "$venv/.rover-fw-complete"
fi
exec "$venv/bin/rover-fw" install --bundle "$here" "$@"

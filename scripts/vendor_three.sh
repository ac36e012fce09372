#!/usr/bin/env bash
# Rebuild the report page's three.js bundle (intergen_phys/assets/web/three.bundle.min.js) from
# the npm registry at pinned versions: the parts of three.js that scripts/web/three-entry.js names,
# bundled by esbuild as one classic script defining the global THREE (a file:// page cannot import
# ES modules beside it). Needs Node.js and npm; run from the repository root.
set -euo pipefail
THREE_VERSION=0.187.0
ESBUILD_VERSION=0.25.12
root=$(pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp scripts/web/three-entry.js "$work/entry.js"
cd "$work"
npm init -y >/dev/null
npm install --no-audit --no-fund --silent "three@$THREE_VERSION" "esbuild@$ESBUILD_VERSION"
# esbuild's own launcher needs its install script; the platform binary beside it does not.
bin=$(ls node_modules/@esbuild/*/bin/esbuild | head -1)
"$bin" entry.js --bundle --minify --format=iife --global-name=THREE --legal-comments=inline \
  --outfile="$root/intergen_phys/assets/web/three.bundle.min.js"
cp node_modules/three/LICENSE "$root/intergen_phys/assets/web/three.LICENSE"
echo "three.js $THREE_VERSION bundled: $(wc -c < "$root/intergen_phys/assets/web/three.bundle.min.js") bytes"

#!/usr/bin/env bash
# Quick start, command 1: set up, then run every available backend on the shipped
# cases and shaders, writing the report to reports/latest (or the folder given).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/conformance run --out "${1:-reports/latest}"

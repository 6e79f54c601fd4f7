#!/usr/bin/env bash
# Install gaitwatch as a systemd service on this machine (run as root from the repository).
#
#   sudo deploy/install.sh            # install or upgrade, enable the service
#   sudo deploy/install.sh --start    # ... and start it now
#
# What it does: a virtual environment in /opt/gaitwatch/venv with gaitwatch installed,
# /etc/gaitwatch/config.toml from the example (kept if present), the unit
# /etc/systemd/system/gaitwatch.service, the operator guide in /usr/share/doc/gaitwatch.
set -euo pipefail

PREFIX=/opt/gaitwatch
CONF_DIR=/etc/gaitwatch
DOC_DIR=/usr/share/doc/gaitwatch
UNIT=/etc/systemd/system/gaitwatch.service
PYTHON=${PYTHON:-python3}
REPO="$(cd "$(dirname "$0")/.." && pwd)"
START=0
for arg in "$@"; do
    case "$arg" in
        --start) START=1 ;;
        -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
        *) echo "install.sh: unknown option $arg (try --help)" >&2; exit 2 ;;
    esac
done

if [ "$(id -u)" -ne 0 ]; then
    echo "install.sh: run as root (sudo deploy/install.sh)" >&2
    exit 1
fi
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
    echo "install.sh: Python >= 3.11 is needed (set PYTHON=/path/to/python3.11)" >&2
    exit 1
fi

echo "installing gaitwatch from $REPO into $PREFIX/venv"
mkdir -p "$PREFIX"
[ -x "$PREFIX/venv/bin/python" ] || "$PYTHON" -m venv "$PREFIX/venv"
"$PREFIX/venv/bin/python" -m pip install --quiet --upgrade pip
"$PREFIX/venv/bin/python" -m pip install --quiet "$REPO"

install -d -m 0755 "$CONF_DIR" "$DOC_DIR"
if [ ! -e "$CONF_DIR/config.toml" ]; then
    install -m 0644 "$REPO/deploy/config.example.toml" "$CONF_DIR/config.toml"
    echo "wrote $CONF_DIR/config.toml: edit the camera, its calibration and the height"
else
    echo "kept the existing $CONF_DIR/config.toml"
fi
install -m 0644 "$REPO/deploy/OPERATOR.md" "$DOC_DIR/OPERATOR.md"
install -m 0644 "$REPO/deploy/gaitwatch.service" "$UNIT"

if command -v systemd-analyze >/dev/null; then
    systemd-analyze verify "$UNIT"
fi
systemctl daemon-reload
systemctl enable gaitwatch.service

if ! GAITWATCH_CONFIG="$CONF_DIR/config.toml" "$PREFIX/venv/bin/gaitwatch" run --validate-config; then
    echo "the configuration is not valid yet: fix $CONF_DIR/config.toml, then" >&2
    echo "  systemctl start gaitwatch" >&2
    exit 0
fi
if [ "$START" -eq 1 ]; then
    systemctl restart gaitwatch.service
    systemctl --no-pager status gaitwatch.service || true
else
    echo "enabled; start it with: systemctl start gaitwatch"
fi

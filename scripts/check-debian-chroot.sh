#!/usr/bin/env bash
# Check README's Quick start on a fresh Debian machine: debootstrap a minimal Debian
# RELEASE (bookworm = 12, trixie = 13) into ROOT, clone this repository's committed
# BRANCH into it, and run, as root and with nice, `make test` then `make demo` exactly as
# README says (each installs the Debian packages and the .venv it needs first).
#
#   sudo scripts/check-debian-chroot.sh RELEASE [ROOT]     (ROOT: /work/chroots/RELEASE)
#
# The chroot gets what a fresh machine on this network would have: this machine's Debian
# mirror (with RELEASE-updates and the security suite), its DNS (/etc/resolv.conf), its
# local CA certificates (the egress proxy's), its pip configuration (/etc/pip.conf,
# /etc/xdg/pip, ~/.config/pip, the PIP_* variables) and the local wheel folders and
# indexes that configuration names under /opt (bind-mounted read-only). Nothing else of
# this machine: the environment is reset (env -i), so no pyenv, no ccache, no .venv.
# Debootstrap's minbase variant plus git, make and ca-certificates: everything else is
# left to the Makefile. Logs: ROOT/root/logs/make-TARGET.log; the summary is printed.
# Environment: TARGETS (default "test demo"), BRANCH (default: the current branch),
# MIRROR (default: the first Debian mirror in /etc/apt/sources.list*).
# Not part of make test: it downloads ~1 GB and takes 20-90 minutes (docs/reliability.md,
# "Fresh Debian machines").
set -euo pipefail
release=${1:?usage: $0 bookworm|trixie [ROOT]}
root=${2:-/work/chroots/$release}
here=$(cd "$(dirname "$0")/.." && pwd)
targets=${TARGETS:-test demo}
branch=${BRANCH:-$(git -C "$here" rev-parse --abbrev-ref HEAD)}
[ "$(id -u)" -eq 0 ] || { echo "error: run as root (debootstrap, chroot, mount)" >&2; exit 1; }
mkdir -p "$root"
root=$(cd "$root" && pwd)
if git -C "$root" rev-parse --git-dir >/dev/null 2>&1; then
  echo "error: $root is inside a git tree; put the chroot outside any repository" >&2; exit 1
fi
if [ -z "${MIRROR:-}" ]; then
  MIRROR=$(grep -h -o -E 'https?://[^ ]+/debian/?( |$)' /etc/apt/sources.list \
    /etc/apt/sources.list.d/* 2>/dev/null | head -1 | xargs || true)
  MIRROR=${MIRROR:-http://deb.debian.org/debian}
fi
security=${MIRROR%/debian*}/debian-security

# 1. A fresh minimal Debian (skipped when ROOT already holds one: remove it for a new run).
if [ ! -x "$root/usr/bin/apt-get" ]; then
  command -v debootstrap >/dev/null || apt-get install -y debootstrap
  nice debootstrap --variant=minbase --include=ca-certificates,git,make \
    "$release" "$root" "$MIRROR"
fi
cat > "$root/etc/apt/sources.list" <<EOF
deb $MIRROR $release main
deb $MIRROR $release-updates main
deb $security $release-security main
EOF

# 2. This machine's network access: DNS, CA certificates, pip configuration and indexes.
cp /etc/resolv.conf "$root/etc/resolv.conf"
if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
  mkdir -p "$root/usr/local/share/ca-certificates"
  cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
  chroot "$root" update-ca-certificates >/dev/null
fi
[ -f /etc/pip.conf ] && cp /etc/pip.conf "$root/etc/pip.conf"
[ -d /etc/xdg/pip ] && mkdir -p "$root/etc/xdg" && cp -r /etc/xdg/pip "$root/etc/xdg/"
[ -d "$HOME/.config/pip" ] && mkdir -p "$root/root/.config" && cp -r "$HOME/.config/pip" "$root/root/.config/"
pip_env=()
while IFS= read -r v; do pip_env+=("$v"); done < <(env | grep '^PIP_' || true)

mounts=()
bind() {  # bind SRC DEST [ro]
  mkdir -p "$root$2"
  mount --bind "$1" "$root$2"
  [ "${3:-}" = ro ] && mount -o remount,bind,ro "$root$2"
  mounts=("$root$2" "${mounts[@]}")
}
cleanup() { for m in "${mounts[@]}"; do umount -l "$m" || true; done; }
trap cleanup EXIT
mount -t proc proc "$root/proc" && mounts=("$root/proc" "${mounts[@]}")
bind /sys /sys
bind /dev /dev
bind /dev/pts /dev/pts
# the local wheel folders and indexes the pip configuration names (file:// and find-links)
for d in $(cat /etc/pip.conf /etc/xdg/pip/pip.conf "$HOME/.config/pip/pip.conf" 2>/dev/null |
  grep -o -E '(file://)?/opt/[^ ]+' | sed -E 's|^file://||; s|/simple/?$||' | sort -u) \
  ${PIP_FIND_LINKS:-}; do
  [ -d "$d" ] && bind "$d" "$d" ro
done

# 3. A fresh clone of the committed branch, then README's commands as root, with nice.
rm -rf "$root/srv/camproj.git" "$root/root/camproj" "$root/root/logs"
git clone -q --bare --branch "$branch" "$here" "$root/srv/camproj.git"
mkdir -p "$root/root/logs"
run() {
  chroot "$root" env -i HOME=/root LANG=C.UTF-8 TERM=dumb \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin "${pip_env[@]}" \
    bash -c "$1"
}
run "git clone -q --branch '$branch' /srv/camproj.git /root/camproj"
commit=$(run "git -C /root/camproj rev-parse --short HEAD")
status=0
for t in $targets; do
  start=$(date +%s)
  rc=0
  run "cd /root/camproj && nice make $t" > "$root/root/logs/make-$t.log" 2>&1 || rc=$?
  secs=$(($(date +%s) - start))
  echo "$release $commit: make $t: exit $rc in $((secs / 60)) min $((secs % 60)) s" |
    tee -a "$root/root/logs/summary.txt"
  [ $rc -eq 0 ] || status=1
done
run "cat /etc/debian_version; python3 --version; /root/camproj/.venv/bin/python -c \
  'import camproj._core as c; print(c.build_info)' 2>/dev/null || true" |
  tee -a "$root/root/logs/summary.txt"
grep -h -E '^(100% tests passed|[0-9]+% tests passed|[0-9]+ (passed|failed))|tests passed|passed|failed' \
  "$root/root/logs/make-test.log" 2>/dev/null | tail -4 | tee -a "$root/root/logs/summary.txt" || true
exit $status

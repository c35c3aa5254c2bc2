#!/usr/bin/env bash
# Make sure latexmk and pdflatex (Debian's TeX Live) are present for `make paper`.
# On Debian as root without them, install the few packages the report needs; elsewhere say
# which packages to install and fail.
set -euo pipefail
PACKAGES="latexmk texlive-latex-base texlive-latex-recommended texlive-fonts-recommended"
if command -v latexmk > /dev/null && command -v pdflatex > /dev/null; then
    exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null; then
    echo "tex: installing $PACKAGES"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q > /dev/null
    apt-get install -y -q --no-install-recommends $PACKAGES > /dev/null
    exit 0
fi
echo "tex: latexmk/pdflatex not found; install them, e.g. apt-get install $PACKAGES" >&2
exit 1

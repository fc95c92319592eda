#!/usr/bin/env bash
# Checks the manifests offline against Kubernetes' own OpenAPI schemas (strict: no unknown
# field), with the `kubernetes-validate` package from PyPI, installed into a virtualenv on
# first use (RELIGHT_K8S_VENV, default ~/.cache/relight-k8s-validate).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${RELIGHT_K8S_VENV:-$HOME/.cache/relight-k8s-validate}"
if [[ ! -x "$venv/bin/kubernetes-validate" ]]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet 'kubernetes-validate==1.37.0'
fi
"$venv/bin/kubernetes-validate" --strict --kubernetes-version "${RELIGHT_K8S_VERSION:-1.31.0}" \
  "$here/volume.yaml" "$here/direct-job.yaml" "$here/layout-job.yaml" "$here/bounce-job.yaml" "$here/merge-job.yaml"

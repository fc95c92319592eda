#!/usr/bin/env bash
# Runs a sharded bake on a Kubernetes cluster: the shared volume, the Indexed Job of direct
# shards, then (when it completes) the layout Job (the cells, laid out once), then the
# Indexed Job of bounce shards, then the merge. Kubernetes has
# no dependency between Jobs, so this script is the sequence: each Job is applied once the
# one before it is complete. Untested on a real cluster (none is reachable from where it was
# written); the manifests are checked against Kubernetes' schemas by
# `deploy/k8s/validate.sh`.
#
#   deploy/k8s/run.sh            # the image relight:latest (deploy/Dockerfile) on the nodes
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
timeout="${RELIGHT_K8S_TIMEOUT:-6h}"
kubectl apply -f "$here/volume.yaml"
for stage in direct layout bounce merge; do
  kubectl apply -f "$here/$stage-job.yaml"
  kubectl wait --for=condition=complete --timeout="$timeout" "job/relight-$stage"
done
echo "merged: /work/out/gallery.bake on the volume relight-work"

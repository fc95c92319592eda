# The shared volume every shard and the merge see at /work: the scene (put it in
# /work/scenes first), the shard files and the merged bake. ReadWriteMany: the shards of a
# stage run at once, on any node. The storage class is the cluster's (NFS, CephFS, EFS, …).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: relight-work
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 20Gi

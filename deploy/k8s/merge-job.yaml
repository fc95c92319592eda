# The merge: every shard file in /work/shards into /work/out/gallery.bake, byte-identical to
# the one-machine bake (after every bounce shard is done).
apiVersion: batch/v1
kind: Job
metadata:
  name: relight-merge
  labels:
    app.kubernetes.io/name: relight
    app.kubernetes.io/component: merge
spec:
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: relight
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: relight:latest
          imagePullPolicy: IfNotPresent
          workingDir: /work
          command: ["relight", "merge", "/work/shards", "-o", "/work/out/gallery.bake"]
          resources:
            requests:
              cpu: "1"
              memory: 4Gi
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: relight-work

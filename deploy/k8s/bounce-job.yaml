# Stage bounce of a sharded bake: bounced light's cells' rays (after every direct shard and
# the layout Job are done; the cells come from /work/shards/cells.layout).
# An Indexed Job: pod i gets JOB_COMPLETION_INDEX = i and traces shard i of SHARDS. SHARDS
# must equal completions; every pod and stage of one bake takes the same relight options
# (merge refuses a mixed set). run.sh applies the jobs in order and waits for each.
apiVersion: batch/v1
kind: Job
metadata:
  name: relight-bounce
  labels:
    app.kubernetes.io/name: relight
    app.kubernetes.io/component: bounce
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: relight
        app.kubernetes.io/component: bounce
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: relight:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "4"
            - name: SCENE
              value: /work/scenes/gallery.gltf
          workingDir: /work
          command: ["sh", "-c"]
          args:
            - exec relight bake "$SCENE" --shard "$JOB_COMPLETION_INDEX/$SHARDS" --stage bounce -o /work/shards
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: relight-work

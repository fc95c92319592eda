# Stage layout of a sharded bake: bounced light's cells, laid out once (after every direct
# shard is done) into /work/shards/cells.layout, for every bounce shard to trace with. One
# pod; the layout is the same whatever --shard it is given, so 0 of SHARDS. Every stage of
# one bake takes the same relight options. run.sh applies the jobs in order and waits for
# each.
apiVersion: batch/v1
kind: Job
metadata:
  name: relight-layout
  labels:
    app.kubernetes.io/name: relight
    app.kubernetes.io/component: layout
spec:
  backoffLimit: 2
  template:
    metadata:
      labels:
        app.kubernetes.io/name: relight
        app.kubernetes.io/component: layout
    spec:
      restartPolicy: Never
      containers:
        - name: layout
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
            - exec relight bake "$SCENE" --shard "0/$SHARDS" --stage layout -o /work/shards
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

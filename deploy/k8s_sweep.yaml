# 10,000 runs of geoloop as a Kubernetes Indexed Job: 100 completions, each pod one shard of the
# same sweep (JOB_COMPLETION_INDEX 0..99, passed with --shards 100). The cluster's scheduler
# places the pods; every pod appends to its own file on a shared volume, so a pod that is
# restarted resumes where it stopped.
#
# The image holds the release binary and the scenes (see the Dockerfile lines in the README):
#   FROM debian:bookworm-slim
#   RUN apt-get update && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 \
#       libgl1-mesa-dri mesa-vulkan-drivers libvulkan1 && rm -rf /var/lib/apt/lists/*
#   COPY target/release/geoloop /opt/geoloop/geoloop
#   COPY scenes /opt/geoloop/scenes
#   WORKDIR /opt/geoloop
#
#   kubectl apply -f deploy/k8s_sweep.yaml
#   (afterwards) geoloop report /results/sweep-*.jsonl --out report/
apiVersion: batch/v1
kind: Job
metadata:
  name: geoloop-sweep
spec:
  completionMode: Indexed
  completions: 100
  parallelism: 100
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: registry.example.com/geoloop:latest
          workingDir: /opt/geoloop
          command: ["/bin/sh", "-c"]
          args:
            - >-
              ./geoloop sweep scenes/sphere_square30.toml scenes/plate_saddle.toml
              --runs 1667 --seed 1 --jobs 2 --quiet --shards 100
              --out /results/sweep-${JOB_COMPLETION_INDEX}.jsonl
          env:
            - name: XDG_RUNTIME_DIR
              value: /tmp
          resources:
            requests: { cpu: "2", memory: 4Gi }
            limits: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: geoloop-results

# A teleop sweep as a Kubernetes Indexed Job (issue 29): one pod a shard.
# Each pod runs `teleop sweep --shard-from-env --shards 8`: Kubernetes sets
# JOB_COMPLETION_INDEX (0..7) in an Indexed Job, and --shards gives the count.
# Outputs go to a shared volume (a ReadWriteMany claim), one directory a shard;
# --resume makes a restarted pod recompute nothing it finished. When the Job
# completes, merge them (a pod, or anywhere the volume is mounted):
#   teleop sweep merge --out /sweeps/study/merged /sweeps/study/shards/{0..7}
apiVersion: batch/v1
kind: Job
metadata:
  name: teleop-sweep
spec:
  completionMode: Indexed
  completions: 8       # = --shards
  parallelism: 8
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sweep
          image: your-registry/teleop:latest   # an image with the teleop binary
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec teleop sweep /sweeps/study/spec.toml
              --out /sweeps/study/shards/$JOB_COMPLETION_INDEX
              --shard-from-env --shards 8 --resume --no-plots --threads 2
          resources:
            requests: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: sweeps, mountPath: /sweeps }
      volumes:
        - name: sweeps
          persistentVolumeClaim: { claimName: teleop-sweeps }

# Flow control: a consumer of /rig/actuator_state tells the rig how far it has processed.
# In as-fast-as-possible mode the rig publishes a block only when every expected consumer
# has processed all but a bounded window of blocks (back-pressure instead of loss).
string consumer                  # consumer name, e.g. "suspension" or "recorder"
string test_id                   # the test the consumer is processing
uint64 next_index                # index of the next actuator sample the consumer expects [-]
uint64 written_index             # index of the next actuator sample the consumer holds durably [-]: the recorder's
                                 # bag has every sample before it in whole chunks that its metadata.yaml counts (a
                                 # kill -9 keeps them); a consumer that keeps nothing (the suspension) = next_index

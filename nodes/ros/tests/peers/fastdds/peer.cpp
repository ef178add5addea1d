// A Fast DDS (C++ API, Debian's libfastrtps 2.9) peer of the socialdrive nodes, on types that
// `fastddsgen` made from the IDL our code generator emits from the .msg files
// (tests/peers/mod.rs builds it). The same modes and JSON lines as the Cyclone C peer
// (tests/peers/cyclone/peer.c):
//
//   brake N TIMEOUT_S BRAKE_MPS2   a planner: answers every state with full braking (a
//                                  re-sent state again, reported once)
//   listen N TIMEOUT_S             a player's audience: states and control until N states
//   publish N TIMEOUT_S            a recorder's source: N commands and N state arrays
//   record TIMEOUT_S QUIET_S       a recorder of the simulator's topics started before it
//                                  (`ros2 bag record`): reads /clock, states, steps, HV
//                                  trajectories and ground truth until none came for QUIET_S
//                                  after the first; prints the count per topic and the stamps
//                                  of the states
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "rosgraph_msgs/msg/ClockPubSubTypes.h"
#include "socialdrive_msgs/msg/ControlCommandPubSubTypes.h"
#include "socialdrive_msgs/msg/GroundTruthArrayPubSubTypes.h"
#include "socialdrive_msgs/msg/HvTrajectoryArrayPubSubTypes.h"
#include "socialdrive_msgs/msg/StepOutcomePubSubTypes.h"
#include "socialdrive_msgs/msg/VehicleStateArrayPubSubTypes.h"

using namespace eprosima::fastdds::dds;
using States = socialdrive_msgs::msg::dds_::VehicleStateArray_;
using Vehicle = socialdrive_msgs::msg::dds_::VehicleState_;
using Command = socialdrive_msgs::msg::dds_::ControlCommand_;
using Clock = std::chrono::steady_clock;

static double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

static void sleep_us(int us) { std::this_thread::sleep_for(std::chrono::microseconds(us)); }

static unsigned long long stamp_ns(const builtin_interfaces::msg::dds_::Time_ &t) {
    return static_cast<unsigned long long>(t.sec()) * 1000000000ull + t.nanosec();
}

static std::string num(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}

template <class T> static T *must(T *p, const char *what) {
    if (!p) {
        std::fprintf(stderr, "fastdds peer: cannot create the %s\n", what);
        std::exit(2);
    }
    return p;
}

int main(int argc, char **argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s brake N T BRAKE | listen N T | publish N T | record T QUIET\n", argv[0]);
        return 2;
    }
    const std::string mode = argv[1];
    const bool record = mode == "record";
    const long n = record ? 0 : std::atol(argv[2]);
    const double timeout = std::atof(record ? argv[2] : argv[3]);
    const double extra = record ? std::atof(argv[3]) : (argc > 4 ? std::atof(argv[4]) : 0.0);

    DomainParticipant *dp =
        must(DomainParticipantFactory::get_instance()->create_participant(0, PARTICIPANT_QOS_DEFAULT), "participant");
    TypeSupport states_type(new socialdrive_msgs::msg::dds_::VehicleStateArray_PubSubType());
    TypeSupport control_type(new socialdrive_msgs::msg::dds_::ControlCommand_PubSubType());
    states_type.register_type(dp);
    control_type.register_type(dp);
    Topic *states_topic =
        must(dp->create_topic("rt/simulator/vehicle_states", states_type.get_type_name(), TOPIC_QOS_DEFAULT), "topic");
    Topic *control_topic =
        must(dp->create_topic("rt/planner/control", control_type.get_type_name(), TOPIC_QOS_DEFAULT), "topic");
    Subscriber *sub = must(dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT), "subscriber");
    Publisher *pub = must(dp->create_publisher(PUBLISHER_QOS_DEFAULT), "publisher");

    DataReaderQos rq = DATAREADER_QOS_DEFAULT;
    rq.reliability().kind = RELIABLE_RELIABILITY_QOS;
    rq.durability().kind = VOLATILE_DURABILITY_QOS;
    rq.history().kind = KEEP_LAST_HISTORY_QOS;
    rq.history().depth = mode == "brake" ? 10 : 5000;
    rq.resource_limits().max_samples = 5000;
    rq.resource_limits().max_samples_per_instance = 5000;
    DataWriterQos wq = DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind = RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = VOLATILE_DURABILITY_QOS;
    wq.history().kind = mode == "publish" ? KEEP_ALL_HISTORY_QOS : KEEP_LAST_HISTORY_QOS;
    wq.history().depth = 10;

    std::ostringstream out;
    const auto start = Clock::now();
    if (mode == "brake") {
        DataReader *reader = must(sub->create_datareader(states_topic, rq), "states reader");
        DataWriter *writer = must(pub->create_datawriter(control_topic, wq), "control writer");
        std::string speeds, counts, stamps, frames;
        std::vector<std::string> seen;
        long got = 0;
        unsigned long long previous = ~0ull;
        // Answers a state with full braking, stamped and framed as the state.
        const auto brake_answer = [&](const States &s) {
            Command c;
            c.header(s.header());
            c.acceleration(-extra);
            c.steering(0.0);
            writer->write(&c);
        };
        while (got < n && since(start) < timeout) {
            States s;
            SampleInfo info;
            if (reader->take_next_sample(&s, &info) != ReturnCode_t::RETCODE_OK) {
                sleep_us(500);
                continue;
            }
            if (!info.valid_data) continue;
            // The simulator re-sends a state while it waits (our answer may have gone out
            // before Fast DDS matched our writer): answer it again, count it once.
            const unsigned long long stamp = stamp_ns(s.header().stamp());
            brake_answer(s);
            if (stamp == previous) continue;
            previous = stamp;
            const char *sep = got ? "," : "";
            std::string av = "null";
            for (const Vehicle &v : s.vehicles()) {
                if (v.role() == 0) {
                    av = num(v.speed());
                    break;
                }
            }
            speeds += sep + av;
            counts += sep + std::to_string(s.vehicles().size());
            stamps += sep + std::to_string(stamp_ns(s.header().stamp()));
            bool known = false;
            for (auto &f : seen) known = known || f == s.header().frame_id();
            if (!known) {
                frames += std::string(seen.empty() ? "" : ",") + "\"" + s.header().frame_id() + "\"";
                seen.push_back(s.header().frame_id());
            }
            got++;
        }
        // The last answer must outlive us: were the participant deleted the moment it was
        // written, a datagram lost on a busy machine could not be repaired and the simulator
        // would wait in vain. Until the simulator acknowledged everything (or left), for at
        // most 3 s, answer whatever it re-sends meanwhile.
        const eprosima::fastrtps::Duration_t tick(0, 20000000);
        for (const auto linger = Clock::now(); since(linger) < 3.0;) {
            States s;
            SampleInfo info;
            while (reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
                if (info.valid_data) brake_answer(s);
            }
            if (writer->wait_for_acknowledgments(tick) == ReturnCode_t::RETCODE_OK) break;
            PublicationMatchedStatus m;
            writer->get_publication_matched_status(m);
            if (m.current_count == 0) break;
        }
        out << "{\"received\":" << got << ",\"speeds\":[" << speeds << "],\"counts\":[" << counts
            << "],\"stamps\":[" << stamps << "],\"frame_ids\":[" << frames << "]}";
    } else if (mode == "listen") {
        DataReader *sr = must(sub->create_datareader(states_topic, rq), "states reader");
        DataReader *cr = must(sub->create_datareader(control_topic, rq), "control reader");
        std::string st, co;
        long got = 0, commands = 0;
        double drain_until = -1.0;
        while (since(start) < timeout && (drain_until < 0 || since(start) < drain_until)) {
            bool idle = true;
            States s;
            SampleInfo info;
            while (sr->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
                idle = false;
                if (!info.valid_data) continue;
                double sx = 0, sy = 0, sv = 0;
                for (const Vehicle &v : s.vehicles()) {
                    sx += v.x();
                    sy += v.y();
                    sv += v.speed();
                }
                st += std::string(got ? "," : "") + "[" + std::to_string(stamp_ns(s.header().stamp())) + "," +
                      std::to_string(s.vehicles().size()) + "," + num(sx) + "," + num(sy) + "," + num(sv) + "]";
                got++;
            }
            Command c;
            while (cr->take_next_sample(&c, &info) == ReturnCode_t::RETCODE_OK) {
                idle = false;
                if (!info.valid_data) continue;
                co += std::string(commands ? "," : "") + "[" + std::to_string(stamp_ns(c.header().stamp())) + "," +
                      num(c.acceleration()) + "," + num(c.steering()) + "]";
                commands++;
            }
            if (got >= n && drain_until < 0) drain_until = since(start) + 0.5;
            if (idle) sleep_us(500);
        }
        out << "{\"received\":" << got << ",\"states\":[" << st << "],\"controls\":[" << co << "]}";
    } else if (mode == "publish") {
        DataWriter *sw = must(pub->create_datawriter(states_topic, wq), "states writer");
        DataWriter *cw = must(pub->create_datawriter(control_topic, wq), "control writer");
        for (;;) {
            PublicationMatchedStatus a, b;
            sw->get_publication_matched_status(a);
            cw->get_publication_matched_status(b);
            if (a.current_count > 0 && b.current_count > 0) break;
            if (since(start) > timeout) {
                std::fprintf(stderr, "fastdds peer: no reader matched\n");
                return 3;
            }
            sleep_us(10000);
        }
        // The reader's side matches our writers a moment later.
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        long sent = 0;
        for (long i = 0; i < n; i++) {
            Command c;
            c.header().stamp().sec(static_cast<int32_t>(i));
            c.header().stamp().nanosec(500000000u);
            c.header().frame_id("map" + std::to_string(i));
            c.acceleration(static_cast<double>(i) * 0.5 - 2.0);
            c.steering(static_cast<double>(i) * -0.125);
            States s;
            s.header().stamp().sec(static_cast<int32_t>(i));
            s.header().stamp().nanosec(7);
            s.header().frame_id("intersection");
            for (uint32_t k = 0; k < static_cast<uint32_t>(i % 5); k++) {
                Vehicle v;
                v.id(k);
                v.role(k != 0);
                v.x(static_cast<double>(i) * 0.1 + static_cast<double>(k));
                v.y(-static_cast<double>(k));
                v.vx(1.0);
                v.vy(0.5);
                v.heading(0.25);
                v.speed(9.0);
                v.length(5.0);
                v.width(2.0);
                s.vehicles().push_back(v);
            }
            if (!cw->write(&c) || !sw->write(&s)) {
                std::fprintf(stderr, "fastdds peer: write %ld failed\n", i);
                return 3;
            }
            sent++;
            sleep_us(2000);
        }
        // Until every matched reader acknowledged everything, or none is left (a recorder
        // leaves once it has what it wanted, and Fast DDS may hear of that only when its lease
        // ends), for at most 3 s.
        const eprosima::fastrtps::Duration_t tick(0, 100000000);
        bool acked = false;
        for (const auto acks_from = Clock::now(); !acked && since(acks_from) < 3.0;) {
            acked = sw->wait_for_acknowledgments(tick) == ReturnCode_t::RETCODE_OK &&
                    cw->wait_for_acknowledgments(tick) == ReturnCode_t::RETCODE_OK;
            PublicationMatchedStatus a, b;
            sw->get_publication_matched_status(a);
            cw->get_publication_matched_status(b);
            if (a.current_count == 0 && b.current_count == 0) break;
        }
        out << "{\"sent\":" << sent << ",\"acked\":" << (acked ? "true" : "false") << "}";
    } else if (record) {
        // One reader per topic, each of the simulator's types.
        TypeSupport clock_type(new rosgraph_msgs::msg::dds_::Clock_PubSubType());
        TypeSupport step_type(new socialdrive_msgs::msg::dds_::StepOutcome_PubSubType());
        TypeSupport traj_type(new socialdrive_msgs::msg::dds_::HvTrajectoryArray_PubSubType());
        TypeSupport truth_type(new socialdrive_msgs::msg::dds_::GroundTruthArray_PubSubType());
        for (TypeSupport *t : {&clock_type, &step_type, &traj_type, &truth_type}) t->register_type(dp);
        auto reader = [&](const char *name, TypeSupport &t) {
            Topic *topic = must(dp->create_topic(name, t.get_type_name(), TOPIC_QOS_DEFAULT), "topic");
            return must(sub->create_datareader(topic, rq), "reader");
        };
        DataReader *states = must(sub->create_datareader(states_topic, rq), "states reader");
        DataReader *clock = reader("rt/clock", clock_type);
        DataReader *steps = reader("rt/simulator/step", step_type);
        DataReader *trajs = reader("rt/simulator/hv_trajectories", traj_type);
        DataReader *truth = reader("rt/simulator/ground_truth", truth_type);
        long counts[5] = {0, 0, 0, 0, 0};
        std::string stamps;
        double last = -1.0;
        rosgraph_msgs::msg::dds_::Clock_ c;
        socialdrive_msgs::msg::dds_::StepOutcome_ so;
        socialdrive_msgs::msg::dds_::HvTrajectoryArray_ ta;
        socialdrive_msgs::msg::dds_::GroundTruthArray_ gt;
        while (since(start) < timeout && (last < 0 || since(start) - last < extra)) {
            bool idle = true;
            SampleInfo info;
            States s;
            while (states->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
                idle = false;
                if (!info.valid_data) continue;
                stamps += std::string(counts[0] ? "," : "") + std::to_string(stamp_ns(s.header().stamp()));
                counts[0]++;
            }
            auto drain = [&](DataReader *r, void *sample, long &count) {
                while (r->take_next_sample(sample, &info) == ReturnCode_t::RETCODE_OK) {
                    idle = false;
                    count += info.valid_data ? 1 : 0;
                }
            };
            drain(clock, &c, counts[1]);
            drain(steps, &so, counts[2]);
            drain(trajs, &ta, counts[3]);
            drain(truth, &gt, counts[4]);
            if (!idle) last = since(start);
            else sleep_us(500);
        }
        out << "{\"states\":" << counts[0] << ",\"clock\":" << counts[1] << ",\"step\":" << counts[2]
            << ",\"hv_trajectories\":" << counts[3] << ",\"ground_truth\":" << counts[4] << ",\"stamps\":["
            << stamps << "]}";
    } else {
        std::fprintf(stderr, "fastdds peer: unknown mode %s\n", mode.c_str());
        return 2;
    }
    std::printf("%s\n", out.str().c_str());
    std::fflush(stdout);
    dp->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(dp);
    return 0;
}
